// nodes/devices/wfdb.cpp — WFDB header, signal and annotation readers (see wfdb.hpp).
#include "nodes/devices/wfdb.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace cathflow::devices::wfdb {

namespace {

std::string show(std::string_view s) {
  std::string out = "'";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", u);
      out += buf;
    } else {
      out += c;
    }
    if (out.size() > 80) {
      out += "...";
      break;
    }
  }
  return out + "'";
}

std::string make_message(const std::string& file, long line, const std::string& field,
                         const std::string& expected, const std::string& found) {
  std::ostringstream m;
  m << (file.empty() ? std::string("<buffer>") : file);
  if (line >= 0) m << ':' << line;
  m << ": ";
  if (!field.empty()) m << field << ": ";
  m << "expected " << expected << ", found " << found;
  return m.str();
}

bool parse_long(std::string_view s, long& out) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

bool parse_int(std::string_view s, int& out) {
  long v = 0;
  if (!parse_long(s, v) || v < std::numeric_limits<int>::min() ||
      v > std::numeric_limits<int>::max())
    return false;
  out = static_cast<int>(v);
  return true;
}

bool parse_double(std::string_view s, double& out) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size() && std::isfinite(out);
}

std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i >= line.size()) break;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

// Position (in `line`) where the n-th whitespace-separated token starts.
std::size_t token_start(std::string_view line, std::size_t n) {
  std::size_t i = 0, k = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i >= line.size()) break;
    if (k == n) return i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    ++k;
  }
  return line.size();
}

struct HeaderParser {
  const std::string& file;
  long line_no = 0;

  [[noreturn]] void fail(const std::string& field, const std::string& expected,
                         const std::string& found) const {
    throw WfdbError(file, line_no, field, expected, found);
  }

  void record_line(std::string_view line, Header& h) {
    const auto tok = split_ws(line);
    // name[/nseg]
    std::string_view name = tok[0];
    if (auto slash = name.find('/'); slash != std::string_view::npos) {
      fail("record name", "a single-segment record (multi-segment records are not supported)",
           show(name));
    }
    if (name.size() > 64) fail("record name", "at most 64 characters", show(name));
    h.record_name = std::string(name);
    if (tok.size() < 2) fail("number of signals", "a number after the record name", "nothing");
    if (!parse_int(tok[1], h.num_signals) || h.num_signals < 0 || h.num_signals > 4096)
      fail("number of signals", "an integer in [0, 4096]", show(tok[1]));
    if (tok.size() >= 3) {
      // freq[/cfreq[(base)]]
      std::string_view f = tok[2];
      std::string_view rest;
      if (auto slash = f.find('/'); slash != std::string_view::npos) {
        rest = f.substr(slash + 1);
        f = f.substr(0, slash);
      }
      if (!parse_double(f, h.sampling_frequency) || h.sampling_frequency <= 0 ||
          h.sampling_frequency > 1e7)
        fail("sampling frequency", "a positive number of Hz (at most 1e7)", show(tok[2]));
      if (!rest.empty()) {
        std::string_view cf = rest, base;
        if (auto par = rest.find('('); par != std::string_view::npos) {
          if (rest.back() != ')') fail("counter frequency", "cfreq(base)", show(tok[2]));
          cf = rest.substr(0, par);
          base = rest.substr(par + 1, rest.size() - par - 2);
          if (!parse_double(base, h.base_counter))
            fail("base counter value", "a number", show(base));
        }
        if (!parse_double(cf, h.counter_frequency) || h.counter_frequency <= 0)
          fail("counter frequency", "a positive number", show(cf));
      }
    }
    if (tok.size() >= 4) {
      if (!parse_long(tok[3], h.num_samples) || h.num_samples < 0)
        fail("number of samples", "a non-negative integer", show(tok[3]));
    }
    if (tok.size() >= 5) h.base_time = std::string(tok[4]);
    if (tok.size() >= 6) h.base_date = std::string(tok[5]);
    if (tok.size() > 6)
      fail("record line", "at most 6 fields (name nsig freq nsamp time date)",
           std::to_string(tok.size()) + " fields");
  }

  void signal_line(std::string_view line, Header& h) {
    const auto tok = split_ws(line);
    SignalSpec s;
    s.header_line = line_no;
    s.file_name = std::string(tok[0]);
    if (tok.size() < 2) fail("format", "a signal format after the file name", "nothing");
    // format[xspf][:skew][+offset]
    std::string_view f = tok[1];
    std::string_view spf, skew, off;
    if (auto p = f.find('+'); p != std::string_view::npos) {
      off = f.substr(p + 1);
      f = f.substr(0, p);
    }
    if (auto p = f.find(':'); p != std::string_view::npos) {
      skew = f.substr(p + 1);
      f = f.substr(0, p);
    }
    if (auto p = f.find('x'); p != std::string_view::npos) {
      spf = f.substr(p + 1);
      f = f.substr(0, p);
    }
    if (!parse_int(f, s.format)) fail("format", "a format number (212, 16 or 80)", show(tok[1]));
    if (s.format != 212 && s.format != 16 && s.format != 80)
      fail("format", "212, 16 or 80 (the formats supported)", show(f));
    if (!spf.empty() && (!parse_int(spf, s.samples_per_frame) || s.samples_per_frame != 1))
      fail("samples per frame", "1 (multi-frequency records are not supported)", show(spf));
    if (!skew.empty() && (!parse_int(skew, s.skew) || s.skew != 0))
      fail("skew", "0 (skewed signals are not supported)", show(skew));
    if (!off.empty() && (!parse_long(off, s.byte_offset) || s.byte_offset < 0))
      fail("byte offset", "a non-negative integer", show(off));

    bool baseline_given = false;
    if (tok.size() >= 3) {
      // gain[(baseline)][/units]
      std::string_view g = tok[2];
      if (auto p = g.find('/'); p != std::string_view::npos) {
        s.units = std::string(g.substr(p + 1));
        if (s.units.empty()) fail("units", "a unit name after '/'", show(tok[2]));
        g = g.substr(0, p);
      }
      if (auto p = g.find('('); p != std::string_view::npos) {
        if (g.back() != ')') fail("baseline", "gain(baseline)", show(tok[2]));
        std::string_view b = g.substr(p + 1, g.size() - p - 2);
        if (!parse_double(b, s.baseline)) fail("baseline", "a number", show(b));
        baseline_given = true;
        g = g.substr(0, p);
      }
      double gain = 0;
      if (!parse_double(g, gain) || gain < 0)
        fail("gain", "a non-negative number of adu per unit", show(tok[2]));
      s.gain_given = gain > 0;
      s.gain = gain > 0 ? gain : 200.0;
    }
    if (tok.size() >= 4) {
      if (!parse_int(tok[3], s.adc_resolution) || s.adc_resolution < 0 || s.adc_resolution > 32)
        fail("ADC resolution", "an integer number of bits in [0, 32]", show(tok[3]));
      const int max_bits = s.format == 212 ? 12 : s.format == 16 ? 16 : 8;
      if (s.adc_resolution > max_bits)
        fail("ADC resolution",
             "at most " + std::to_string(max_bits) + " bits for format " + std::to_string(s.format),
             show(tok[3]));
    }
    if (tok.size() >= 5) {
      if (!parse_int(tok[4], s.adc_zero)) fail("ADC zero", "an integer", show(tok[4]));
    }
    if (!baseline_given) s.baseline = s.adc_zero;
    if (tok.size() >= 6) {
      if (!parse_int(tok[5], s.initial_value)) fail("initial value", "an integer", show(tok[5]));
      s.has_initial_value = true;
    }
    if (tok.size() >= 7) {
      if (!parse_int(tok[6], s.checksum) || s.checksum < -32768 || s.checksum > 65535)
        fail("checksum", "a 16-bit integer", show(tok[6]));
      s.has_checksum = true;
    }
    if (tok.size() >= 8) {
      if (!parse_int(tok[7], s.block_size) || s.block_size < 0)
        fail("block size", "a non-negative integer", show(tok[7]));
    }
    if (tok.size() >= 9) {
      std::string_view d = line.substr(token_start(line, 8));
      while (!d.empty() && (d.back() == ' ' || d.back() == '\t')) d.remove_suffix(1);
      s.description = std::string(d);
    }
    h.signals.push_back(std::move(s));
  }
};

}  // namespace

WfdbError::WfdbError(std::string file, long line, std::string field, std::string expected,
                     std::string found)
    : std::runtime_error(make_message(file, line, field, expected, found)),
      file_(std::move(file)),
      field_(std::move(field)),
      expected_(std::move(expected)),
      found_(std::move(found)),
      line_(line) {}

double SignalSpec::to_millivolts(int adc) const {
  double v = (static_cast<double>(adc) - baseline) / gain;
  if (units == "uV" || units == "microvolt") return v * 1e-3;
  if (units == "V") return v * 1e3;
  return v;
}

int Header::find_signal(std::string_view description) const {
  for (std::size_t i = 0; i < signals.size(); ++i)
    if (signals[i].description == description) return static_cast<int>(i);
  return -1;
}

Header parse_header(std::string_view text, const std::string& file) {
  Header h;
  h.file = file;
  HeaderParser p{file};
  bool have_record = false;
  std::size_t pos = 0;
  if (text.find('\0') != std::string_view::npos)
    throw WfdbError(file, -1, "", "a text header", "a NUL byte (a binary file?)");
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++p.line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    // Leading white space is allowed before a comment or a field.
    std::size_t first = 0;
    while (first < line.size() && (line[first] == ' ' || line[first] == '\t')) ++first;
    line.remove_prefix(first);
    if (line.empty()) {
      if (end == text.size()) break;
      continue;
    }
    if (line.front() == '#') {
      std::string_view c = line.substr(1);
      if (!c.empty() && c.front() == ' ') c.remove_prefix(1);
      h.comments.emplace_back(c);
      continue;
    }
    if (!have_record) {
      p.record_line(line, h);
      have_record = true;
    } else if (static_cast<int>(h.signals.size()) < h.num_signals) {
      p.signal_line(line, h);
    } else {
      p.fail("line", "a comment (all " + std::to_string(h.num_signals) + " signals are declared)",
             show(line));
    }
    if (end == text.size()) break;
  }
  if (!have_record) throw WfdbError(file, -1, "record line", "a record line", "none");
  if (static_cast<int>(h.signals.size()) != h.num_signals)
    throw WfdbError(file, p.line_no, "signal lines",
                    std::to_string(h.num_signals) + " signal lines (from the record line)",
                    std::to_string(h.signals.size()));
  // Signals that share a file must be consecutive and share the format.
  for (std::size_t i = 1; i < h.signals.size(); ++i) {
    const auto& s = h.signals[i];
    for (std::size_t j = 0; j + 1 < i; ++j) {
      if (h.signals[j].file_name == s.file_name && h.signals[i - 1].file_name != s.file_name)
        throw WfdbError(file, s.header_line, "file name",
                        "signals of one file on consecutive lines", show(s.file_name));
    }
    if (h.signals[i - 1].file_name == s.file_name) {
      if (h.signals[i - 1].format != s.format)
        throw WfdbError(file, s.header_line, "format",
                        "format " + std::to_string(h.signals[i - 1].format) +
                            " like the other signals of " + show(s.file_name),
                        std::to_string(s.format));
      if (h.signals[i - 1].byte_offset != s.byte_offset)
        throw WfdbError(file, s.header_line, "byte offset",
                        "the same byte offset as the other signals of " + show(s.file_name),
                        std::to_string(s.byte_offset));
    }
  }
  return h;
}

std::vector<std::uint8_t> read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw WfdbError(path.string(), -1, "", "a readable file", "it cannot be opened");
  in.seekg(0, std::ios::end);
  const std::streamoff n = in.tellg();
  if (n < 0) throw WfdbError(path.string(), -1, "", "a regular file", "no size");
  in.seekg(0);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(n));
  if (n > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), n))
    throw WfdbError(path.string(), -1, "", std::to_string(n) + " readable bytes", "a read error");
  return bytes;
}

Header read_header_file(const std::filesystem::path& hea) {
  const auto bytes = read_bytes(hea);
  if (bytes.size() > (1u << 20))
    throw WfdbError(hea.string(), -1, "", "a header of at most 1 MiB",
                    std::to_string(bytes.size()) + " bytes");
  return parse_header(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                      hea.string());
}

std::vector<std::vector<int>> decode_signal_file(const Header& header, std::span<const int> group,
                                                 std::span<const std::uint8_t> bytes,
                                                 const std::string& file) {
  if (group.empty()) return {};
  for (int g : group)
    if (g < 0 || g >= static_cast<int>(header.signals.size()))
      throw std::invalid_argument("decode_signal_file: signal index out of range");
  const SignalSpec& first = header.signals[group[0]];
  const int format = first.format;
  const std::size_t nsig = group.size();
  const std::size_t offset = static_cast<std::size_t>(first.byte_offset);
  if (offset > bytes.size())
    throw WfdbError(file, -1, "byte offset",
                    "at most the file size " + std::to_string(bytes.size()),
                    std::to_string(offset));
  const std::span<const std::uint8_t> data = bytes.subspan(offset);

  // Number of complete frames (one sample of every signal) the data holds.
  std::size_t frames = 0;
  if (format == 16) {
    frames = data.size() / (2 * nsig);
  } else if (format == 80) {
    frames = data.size() / nsig;
  } else {  // 212: 12 bits per sample, pairs of samples in 3 bytes
    const std::size_t samples = data.size() / 3 * 2 + (data.size() % 3 >= 2 ? 1 : 0);
    frames = samples / nsig;
  }
  if (header.num_samples > 0) {
    const auto want = static_cast<std::size_t>(header.num_samples);
    if (frames < want)
      throw WfdbError(
          file, -1, "length",
          std::to_string(want) + " samples per signal (from the header " + header.file + ")",
          std::to_string(frames) + " in " + std::to_string(data.size()) + " bytes");
    frames = want;
  }
  std::vector<std::vector<int>> out(nsig, std::vector<int>(frames));
  if (format == 16) {
    for (std::size_t i = 0; i < frames; ++i)
      for (std::size_t k = 0; k < nsig; ++k) {
        const std::size_t b = 2 * (i * nsig + k);
        out[k][i] = static_cast<std::int16_t>(static_cast<std::uint16_t>(data[b]) |
                                              (static_cast<std::uint16_t>(data[b + 1]) << 8));
      }
  } else if (format == 80) {
    for (std::size_t i = 0; i < frames; ++i)
      for (std::size_t k = 0; k < nsig; ++k) out[k][i] = static_cast<int>(data[i * nsig + k]) - 128;
  } else {
    const std::size_t total = frames * nsig;
    for (std::size_t n = 0; n < total; ++n) {
      const std::size_t b = (n / 2) * 3;
      int v;
      if (n % 2 == 0)
        v = data[b] | ((data[b + 1] & 0x0F) << 8);
      else
        v = data[b + 2] | ((data[b + 1] & 0xF0) << 4);
      if (v & 0x800) v -= 0x1000;
      out[n % nsig][n / nsig] = v;
    }
  }
  for (std::size_t k = 0; k < nsig; ++k) {
    const SignalSpec& s = header.signals[group[k]];
    const std::string field = "signal " + std::to_string(group[k]) +
                              (s.description.empty() ? "" : " (" + s.description + ")");
    if (s.has_initial_value && frames > 0 && out[k][0] != s.initial_value)
      throw WfdbError(file, -1, field + " initial value",
                      std::to_string(s.initial_value) + " (header " + header.file + " line " +
                          std::to_string(s.header_line) + ")",
                      std::to_string(out[k][0]));
    if (s.has_checksum && header.num_samples > 0) {
      std::uint16_t sum = 0;
      for (int v : out[k]) sum = static_cast<std::uint16_t>(sum + static_cast<std::uint16_t>(v));
      const auto want = static_cast<std::uint16_t>(s.checksum);
      if (sum != want)
        throw WfdbError(file, -1, field + " checksum",
                        std::to_string(static_cast<std::int16_t>(want)) + " (header " +
                            header.file + " line " + std::to_string(s.header_line) + ")",
                        std::to_string(static_cast<std::int16_t>(sum)) +
                            " (the signal file is corrupt or does not belong to this header)");
    }
  }
  return out;
}

Record read_record(const std::filesystem::path& hea) {
  Record r;
  r.header = read_header_file(hea);
  const auto dir = hea.parent_path();
  r.adc.resize(r.header.signals.size());
  std::size_t i = 0;
  std::size_t length = 0;
  bool have_length = false;
  while (i < r.header.signals.size()) {
    std::vector<int> group{static_cast<int>(i)};
    std::size_t j = i + 1;
    while (j < r.header.signals.size() &&
           r.header.signals[j].file_name == r.header.signals[i].file_name)
      group.push_back(static_cast<int>(j++));
    const std::string& fname = r.header.signals[i].file_name;
    if (fname == "-")
      throw WfdbError(r.header.file, r.header.signals[i].header_line, "file name", "a signal file",
                      "'-' (standard input is not supported)");
    if (fname.find("..") != std::string::npos || std::filesystem::path(fname).is_absolute())
      throw WfdbError(r.header.file, r.header.signals[i].header_line, "file name",
                      "a file in the header's folder", show(fname));
    const auto path = dir / fname;
    const auto bytes = read_bytes(path);
    auto decoded = decode_signal_file(r.header, group, bytes, path.string());
    for (std::size_t k = 0; k < group.size(); ++k) {
      if (!have_length) {
        length = decoded[k].size();
        have_length = true;
      } else if (decoded[k].size() != length) {
        throw WfdbError(path.string(), -1, "length",
                        std::to_string(length) + " samples like the other signal files",
                        std::to_string(decoded[k].size()));
      }
      r.adc[group[k]] = std::move(decoded[k]);
    }
    i = j;
  }
  return r;
}

// ---------------------------------------------------------------------------------------------
// Annotations

namespace {
constexpr int kSkip = 59, kNum = 60, kSub = 61, kChn = 62, kAux = 63;

constexpr std::array<const char*, 50> kMnemonics = {
    " ", "N", "L", "R", "a", "V",  "F", "J", "A", "S", "E", "j", "/", "Q", "~", "?", "|",
    "?", "s", "T", "*", "D", "\"", "=", "p", "B", "^", "t", "+", "u", "?", "!", "[", "]",
    "e", "n", "@", "x", "f", "(",  ")", "r", "?", "?", "?", "?", "?", "?", "?", "?"};
}  // namespace

bool is_beat(int code) {
  switch (code) {
    case 1:
    case 2:
    case 3:
    case 4:
    case 5:
    case 6:
    case 7:
    case 8:
    case 9:
    case 10:
    case 11:
    case 12:
    case 13:
    case 25:
    case 30:
    case 34:
    case 35:
    case 37:
    case 38:
    case 41:
      return true;
    default:
      return false;
  }
}

std::string_view code_mnemonic(int code) {
  if (code < 0 || code >= static_cast<int>(kMnemonics.size())) return "?";
  return kMnemonics[code];
}

std::vector<Annotation> parse_annotations(std::span<const std::uint8_t> bytes,
                                          const std::string& file) {
  std::vector<Annotation> out;
  long time = 0;
  int chan = 0, num = 0;
  std::size_t pos = 0;
  auto word = [&](std::size_t at) {
    return static_cast<unsigned>(bytes[at]) | (static_cast<unsigned>(bytes[at + 1]) << 8);
  };
  bool ended = false;
  while (pos + 1 < bytes.size()) {
    const std::size_t at = pos;
    const unsigned w = word(pos);
    pos += 2;
    const int a = static_cast<int>(w >> 10);
    const int i = static_cast<int>(w & 0x3FF);
    if (a == 0 && i == 0) {
      ended = true;
      break;
    }
    if (a == kSkip) {
      if (pos + 4 > bytes.size())
        throw WfdbError(file, static_cast<long>(at), "SKIP", "a 4-byte interval after SKIP",
                        std::to_string(bytes.size() - pos) + " bytes left");
      // PDP-11 long: high 16-bit word first, each word little-endian.
      const std::uint32_t hi = word(pos), lo = word(pos + 2);
      pos += 4;
      const auto skip = static_cast<std::int32_t>((hi << 16) | lo);
      time += skip;
      if (time < 0)
        throw WfdbError(file, static_cast<long>(at), "SKIP", "a time that stays >= 0",
                        std::to_string(time));
      continue;
    }
    if (a == kNum || a == kSub || a == kChn || a == kAux) {
      if (out.empty() && a != kNum && a != kChn)
        throw WfdbError(file, static_cast<long>(at), a == kAux ? "AUX" : "SUB",
                        "an annotation before its modifier", "the modifier first");
      if (a == kNum) {
        num = i;
        if (!out.empty()) out.back().num = i;
      } else if (a == kChn) {
        chan = i;
        if (!out.empty()) out.back().chan = i;
      } else if (a == kSub) {
        out.back().subtype = i;
      } else {
        const std::size_t n = static_cast<std::size_t>(i);
        if (pos + n > bytes.size())
          throw WfdbError(file, static_cast<long>(at), "AUX",
                          std::to_string(n) + " bytes of auxiliary text",
                          std::to_string(bytes.size() - pos) + " bytes left");
        std::string aux(reinterpret_cast<const char*>(bytes.data() + pos), n);
        if (auto z = aux.find('\0'); z != std::string::npos) aux.resize(z);
        out.back().aux = std::move(aux);
        pos += n + (n & 1);
      }
      continue;
    }
    if (a > 49)
      throw WfdbError(file, static_cast<long>(at), "annotation code",
                      "a code in [1, 49] or a modifier (59..63)", std::to_string(a));
    time += i;
    Annotation an;
    an.sample = time;
    an.code = a;
    an.chan = chan;
    an.num = num;
    out.push_back(std::move(an));
  }
  if (!ended && pos < bytes.size())
    throw WfdbError(file, static_cast<long>(pos), "end of file", "whole 16-bit words",
                    "a trailing odd byte");
  return out;
}

std::vector<Annotation> read_annotation_file(const std::filesystem::path& path) {
  return parse_annotations(read_bytes(path), path.string());
}

}  // namespace cathflow::devices::wfdb
