// Recording sessions: stream files, their reader with resynchronisation, recovery on reopen, and
// the session.json index (see session.hpp).
#include "nodes/io/session.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/graph/graph_io.hpp"

namespace cathflow::io {

namespace fs = std::filesystem;

namespace {

constexpr std::uint8_t kMagic[8] = {'C', 'F', 'S', 'T', 'R', 'E', 'A', 'M'};
constexpr std::uint8_t kMarker[4] = {'C', 'F', 'R', '1'};
constexpr std::size_t kMinBody = 40;  // fixed fields before the type name and payload

std::uint32_t le32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
std::uint64_t le64(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(le32(p)) | (static_cast<std::uint64_t>(le32(p + 4)) << 32);
}
void put32(std::vector<std::uint8_t>& o, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) o.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put64(std::vector<std::uint8_t>& o, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) o.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

enum class Parse { Ok, NeedMore, Bad };

/// Tries to parse one record at d[pos]. On NeedMore, `*need` is the total bytes the record needs.
Parse parse_at(std::span<const std::uint8_t> d, std::size_t pos, StreamRecord* out,
               std::size_t* consumed, std::size_t* need, std::string* why) {
  const std::size_t avail = d.size() - pos;
  if (avail < kRecordFrameBytes) {
    *need = kRecordFrameBytes;
    return Parse::NeedMore;
  }
  const std::uint8_t* p = d.data() + pos;
  if (std::memcmp(p, kMarker, 4) != 0) {
    *why = "no record marker (garbage)";
    return Parse::Bad;
  }
  const std::uint32_t len = le32(p + 4);
  if (len > kMaxRecordBody || len < kMinBody) {
    *why = "impossible record length " + std::to_string(len);
    return Parse::Bad;
  }
  if (avail - kRecordFrameBytes < len) {
    *need = kRecordFrameBytes + len;
    return Parse::NeedMore;
  }
  const std::uint32_t want_crc = le32(p + 8);
  const std::uint32_t got_crc =
      crc32(std::span<const std::uint8_t>(p + kRecordFrameBytes, len), crc32({p + 4, 4}));
  if (want_crc != got_crc) {
    std::ostringstream o;
    o << "CRC mismatch (stored " << std::hex << want_crc << ", computed " << got_crc << ")";
    *why = o.str();
    return Parse::Bad;
  }
  const std::uint8_t* b = p + kRecordFrameBytes;
  const std::uint32_t tlen = le32(b + 36);
  if (tlen > len - kMinBody || tlen == 0) {
    *why = "impossible type-name length " + std::to_string(tlen);
    return Parse::Bad;
  }
  if (out) {
    out->timestamp_ns = static_cast<std::int64_t>(le64(b));
    out->seq = le64(b + 8);
    out->set.id = le64(b + 16);
    out->set.index = static_cast<std::int32_t>(le32(b + 24));
    out->set.size = static_cast<std::int32_t>(le32(b + 28));
    out->codec_version = le32(b + 32);
    out->type.assign(reinterpret_cast<const char*>(b + kMinBody), tlen);
    out->payload.assign(b + kMinBody + tlen, b + len);
  }
  *consumed = kRecordFrameBytes + len;
  return Parse::Ok;
}

void add_problem(ScanResult& s, std::uint64_t offset, std::string what) {
  if (s.problems.size() < 100) s.problems.push_back({offset, std::move(what)});
}

std::string errno_text() {
  return std::strerror(errno);
}

}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc) {
  // zlib's crc32 takes uInt lengths: feed large buffers in pieces.
  uLong c = crc;
  std::size_t off = 0;
  while (off < data.size()) {
    const std::size_t n = std::min<std::size_t>(data.size() - off, 1u << 30);
    c = ::crc32(c, data.data() + off, static_cast<uInt>(n));
    off += n;
  }
  return static_cast<std::uint32_t>(c);
}

std::vector<std::uint8_t> stream_header() {
  std::vector<std::uint8_t> h(kMagic, kMagic + 8);
  put32(h, kStreamFormatVersion);
  put32(h, crc32(h));
  return h;
}

void frame_record(const StreamRecord& r, std::vector<std::uint8_t>& out) {
  const std::size_t body = kMinBody + r.type.size() + r.payload.size();
  if (body > kMaxRecordBody)
    throw std::runtime_error("record of " + std::to_string(body) + " bytes exceeds the " +
                             std::to_string(kMaxRecordBody) + "-byte limit of a stream record");
  const std::size_t start = out.size();
  out.insert(out.end(), kMarker, kMarker + 4);
  put32(out, static_cast<std::uint32_t>(body));
  put32(out, 0);  // CRC, filled in below
  put64(out, static_cast<std::uint64_t>(r.timestamp_ns));
  put64(out, r.seq);
  put64(out, r.set.id);
  put32(out, static_cast<std::uint32_t>(r.set.index));
  put32(out, static_cast<std::uint32_t>(r.set.size));
  put32(out, r.codec_version);
  put32(out, static_cast<std::uint32_t>(r.type.size()));
  out.insert(out.end(), r.type.begin(), r.type.end());
  out.insert(out.end(), r.payload.begin(), r.payload.end());
  const std::uint8_t* p = out.data() + start;
  const std::uint32_t c = crc32({p + kRecordFrameBytes, body}, crc32({p + 4, 4}));
  for (int i = 0; i < 4; ++i) out[start + 8 + i] = static_cast<std::uint8_t>(c >> (8 * i));
}

// ---------------------------------------------------------------------------------------------
// StreamReader

StreamReader::StreamReader(fs::path file) : file_(std::move(file)) {
  f_ = std::fopen(file_.c_str(), "rb");
  if (!f_)
    throw std::runtime_error("cannot open stream file " + file_.string() + ": " + errno_text());
  std::error_code ec;
  scan_.total_bytes = fs::file_size(file_, ec);
  rewind();
}

StreamReader::~StreamReader() {
  if (f_) std::fclose(f_);
}

bool StreamReader::fill(std::size_t want) {
  if (buf_.size() - pos_ >= want) return true;
  if (!f_ || eof_) return false;
  if (pos_ > 0) {
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos_));
    buf_offset_ += pos_;
    pos_ = 0;
  }
  while (buf_.size() < want && !eof_) {
    const std::size_t chunk = std::max<std::size_t>(want - buf_.size(), 1u << 20);
    const std::size_t old = buf_.size();
    buf_.resize(old + chunk);
    const std::size_t got = std::fread(buf_.data() + old, 1, chunk, f_);
    buf_.resize(old + got);
    if (got < chunk) {
      if (std::ferror(f_))
        throw std::runtime_error("error reading stream file " + file_.string() + ": " +
                                 errno_text());
      eof_ = true;
    }
  }
  return buf_.size() - pos_ >= want;
}

void StreamReader::rewind() {
  const std::uint64_t total = scan_.total_bytes;
  if (f_) {
    std::fseek(f_, 0, SEEK_SET);
    buf_.clear();
    buf_offset_ = 0;
    eof_ = false;
  }
  pos_ = 0;
  scan_ = ScanResult{};
  scan_.total_bytes = total;
  if (fill(kStreamHeaderBytes) && std::memcmp(buf_.data(), kMagic, 8) == 0 &&
      le32(buf_.data() + 12) == crc32({buf_.data(), 12}) && le32(buf_.data() + 8) >= 1) {
    const std::uint32_t v = le32(buf_.data() + 8);
    if (v > kStreamFormatVersion) {
      add_problem(scan_, 0,
                  "stream format version " + std::to_string(v) +
                      " is newer than this build reads (" + std::to_string(kStreamFormatVersion) +
                      ")");
    } else {
      scan_.header_ok = true;
      pos_ = kStreamHeaderBytes;
      scan_.valid_end = kStreamHeaderBytes;
    }
  } else {
    add_problem(scan_, 0, "missing or damaged stream header (expected \"CFSTREAM\" and a CRC)");
  }
}

const StreamRecord* StreamReader::next() {
  std::optional<std::uint64_t> damaged_from;  // start of a damaged region being skipped
  std::string damage_why;
  StreamRecord& r = rec_;
  for (;;) {
    std::size_t consumed = 0, need = 0;
    std::string why;
    Parse p;
    if (!fill(kRecordFrameBytes)) {
      p = Parse::NeedMore;
      need = kRecordFrameBytes;
    } else {
      p = parse_at(buf_, pos_, &r, &consumed, &need, &why);
      if (p == Parse::NeedMore && fill(need)) continue;  // the window grew: parse again
    }
    const std::uint64_t here = buf_offset_ + pos_;
    if (p == Parse::Ok) {
      if (damaged_from) {
        ++scan_.corrupt;
        scan_.skipped_bytes += here - *damaged_from;
        add_problem(scan_, *damaged_from,
                    damage_why + "; skipped " + std::to_string(here - *damaged_from) + " bytes");
      }
      last_offset_ = here;
      pos_ += consumed;
      scan_.valid_end = buf_offset_ + pos_;
      ++scan_.records;
      if (std::find(scan_.types.begin(), scan_.types.end(), r.type) == scan_.types.end())
        scan_.types.push_back(r.type);
      if (!scan_.first_timestamp_ns) scan_.first_timestamp_ns = r.timestamp_ns;
      scan_.last_timestamp_ns = r.timestamp_ns;
      scan_.max_seq = std::max(scan_.max_seq, r.seq);
      if (r.set.in_set()) scan_.max_set_id = std::max(scan_.max_set_id, r.set.id);
      return &r;
    }
    // Bad, or NeedMore at the end of the data.
    if (p == Parse::NeedMore && buf_.size() - pos_ == 0) {
      // Clean end, or the end of a damaged region with no valid record after it: a torn tail.
      const std::uint64_t end = here;
      if (end > scan_.valid_end) {
        scan_.torn_bytes = end - scan_.valid_end;
        add_problem(scan_, scan_.valid_end,
                    "torn tail: " + std::to_string(scan_.torn_bytes) +
                        " bytes after the last complete record" +
                        (damage_why.empty() ? "" : " (" + damage_why + ")"));
      }
      return nullptr;
    }
    if (!damaged_from) {
      damaged_from = here;
      if (p != Parse::NeedMore)
        damage_why = why;
      else if (need <= kRecordFrameBytes)
        damage_why = "incomplete record frame";
      else
        damage_why = "record length " + std::to_string(need - kRecordFrameBytes) +
                     " runs past the end of the file";
    }
    // Resynchronise: the next marker after this byte.
    ++pos_;
    for (;;) {
      const auto begin = buf_.begin() + static_cast<std::ptrdiff_t>(pos_);
      const auto it = std::search(begin, buf_.end(), kMarker, kMarker + 4);
      if (it != buf_.end()) {
        pos_ = static_cast<std::size_t>(it - buf_.begin());
        break;
      }
      // Keep the last 3 bytes (a marker may straddle the window) and read on.
      const std::size_t keep = std::min<std::size_t>(3, buf_.size() - pos_);
      pos_ = buf_.size() - keep;
      if (!f_ || eof_) {
        pos_ = buf_.size();
        break;
      }
      fill(keep + 1);
      if (buf_.size() - pos_ <= keep && eof_) {
        pos_ = buf_.size();
        break;
      }
    }
  }
}

ScanResult scan_stream_buffer(std::span<const std::uint8_t> data, const RecordCallback& on_record) {
  // A reader over the buffer: the same parser as for files.
  ScanResult out;
  try {
    std::vector<std::uint8_t> copy(data.begin(), data.end());
    StreamReader reader(std::move(copy));
    while (auto r = reader.next())
      if (on_record) on_record(*r, reader.last_offset());
    out = reader.scan();
  } catch (const std::exception& e) {
    add_problem(out, 0, e.what());
  }
  return out;
}

StreamReader::StreamReader(std::vector<std::uint8_t> data) : file_("<buffer>") {
  buf_ = std::move(data);
  eof_ = true;
  scan_.total_bytes = buf_.size();
  rewind();
}

ScanResult scan_stream_file(const fs::path& file, const RecordCallback& on_record) {
  StreamReader reader(file);
  while (auto r = reader.next())
    if (on_record) on_record(*r, reader.last_offset());
  return reader.scan();
}

// ---------------------------------------------------------------------------------------------
// Index

namespace {
json opt_ts(const std::optional<std::int64_t>& v) {
  return v ? json(*v) : json(nullptr);
}
std::optional<std::int64_t> get_opt_ts(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || j[key].is_null()) return std::nullopt;
  if (!j[key].is_number_integer())
    throw std::runtime_error(where + "." + key + ": expected an integer, found " + j[key].dump());
  return j[key].get<std::int64_t>();
}
std::uint64_t get_u64(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number_unsigned())
    throw std::runtime_error(where + "." + key + ": expected a non-negative integer, found " +
                             (j.contains(key) ? j[key].dump() : std::string("nothing")));
  return j[key].get<std::uint64_t>();
}
}  // namespace

json SessionIndex::to_json() const {
  json streams_j = json::object();
  for (const auto& [name, s] : streams) {
    streams_j[name] = json{{"file", s.file},
                           {"types", s.types},
                           {"records", s.records},
                           {"first_timestamp_ns", opt_ts(s.first_timestamp_ns)},
                           {"last_timestamp_ns", opt_ts(s.last_timestamp_ns)},
                           {"bytes", s.bytes},
                           {"corrupt_regions", s.corrupt},
                           {"max_seq", s.max_seq},
                           {"max_set_id", s.max_set_id}};
  }
  return json{{"format", "cathflow-session"}, {"version", 1}, {"streams", streams_j}};
}

SessionIndex SessionIndex::from_json(const json& j) {
  // Checked without json::value(), which throws json::type_error when "format" is not a string.
  if (!j.is_object() || !j.contains("format") || !j["format"].is_string() ||
      j["format"].get<std::string>() != "cathflow-session")
    throw std::runtime_error("format: expected \"cathflow-session\"");
  if (!j.contains("streams") || !j["streams"].is_object())
    throw std::runtime_error("streams: expected an object");
  SessionIndex idx;
  for (const auto& [name, s] : j["streams"].items()) {
    const std::string where = "streams." + name;
    if (!s.is_object()) throw std::runtime_error(where + ": expected an object");
    StreamInfo info;
    info.name = name;
    if (!s.contains("file") || !s["file"].is_string())
      throw std::runtime_error(where + ".file: expected a string");
    info.file = s["file"].get<std::string>();
    if (s.contains("types")) {
      if (!s["types"].is_array()) throw std::runtime_error(where + ".types: expected an array");
      for (const auto& t : s["types"]) {
        if (!t.is_string()) throw std::runtime_error(where + ".types: expected strings");
        info.types.push_back(t.get<std::string>());
      }
    }
    info.records = get_u64(s, "records", where);
    info.bytes = get_u64(s, "bytes", where);
    info.first_timestamp_ns = get_opt_ts(s, "first_timestamp_ns", where);
    info.last_timestamp_ns = get_opt_ts(s, "last_timestamp_ns", where);
    if (s.contains("corrupt_regions")) info.corrupt = get_u64(s, "corrupt_regions", where);
    if (s.contains("max_seq")) info.max_seq = get_u64(s, "max_seq", where);
    if (s.contains("max_set_id")) info.max_set_id = get_u64(s, "max_set_id", where);
    idx.streams[name] = std::move(info);
  }
  return idx;
}

bool valid_stream_name(const std::string& name) {
  if (name.empty() || name.size() > 200 || name[0] == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-' || c == '.';
  });
}

fs::path stream_path(const fs::path& session, const std::string& stream) {
  if (!valid_stream_name(stream))
    throw std::runtime_error("stream name '" + stream +
                             "' is not valid (expected letters, digits, '_', '-', '.', not "
                             "starting with '.')");
  return session / (stream + kStreamExtension);
}

StreamInfo info_from_scan(const std::string& name, const ScanResult& s) {
  StreamInfo i;
  i.name = name;
  i.file = name + kStreamExtension;
  i.types = s.types;
  i.records = s.records;
  i.first_timestamp_ns = s.first_timestamp_ns;
  i.last_timestamp_ns = s.last_timestamp_ns;
  i.bytes = s.total_bytes;
  i.corrupt = s.corrupt;
  i.max_seq = s.max_seq;
  i.max_set_id = s.max_set_id;
  return i;
}

namespace {
std::vector<std::string> stream_files(const fs::path& session) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(session, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string fn = e.path().filename().string();
    const std::string ext = kStreamExtension;
    if (fn.size() > ext.size() && fn.compare(fn.size() - ext.size(), ext.size(), ext) == 0)
      names.push_back(fn.substr(0, fn.size() - ext.size()));
  }
  std::sort(names.begin(), names.end());
  return names;
}

/// The index of the streams on disk except `skip`, trusting session.json where sizes match.
SessionIndex index_except(const fs::path& session, const std::set<std::string>& skip,
                          int* rebuilt) {
  SessionIndex old;
  bool have_old = false;
  const fs::path ip = session / kIndexFile;
  if (fs::exists(ip)) {
    try {
      std::ifstream in(ip);
      old = SessionIndex::from_json(json::parse(in));
      have_old = true;
    } catch (const std::exception&) {
      have_old = false;
    }
  }
  if (rebuilt) *rebuilt = have_old ? 0 : -1;
  SessionIndex idx;
  for (const auto& name : stream_files(session)) {
    if (skip.count(name)) continue;
    const fs::path file = session / (name + kStreamExtension);
    std::error_code ec;
    const std::uint64_t size = fs::file_size(file, ec);
    auto it = old.streams.find(name);
    if (have_old && it != old.streams.end() && !ec && it->second.bytes == size) {
      idx.streams[name] = it->second;
      continue;
    }
    try {
      idx.streams[name] = info_from_scan(name, scan_stream_file(file));
    } catch (const std::exception&) {
      continue;  // unreadable: left out of the index
    }
    if (rebuilt && *rebuilt >= 0) ++*rebuilt;
  }
  return idx;
}
}  // namespace

SessionIndex rebuild_session_index(const fs::path& session) {
  SessionIndex idx;
  for (const auto& name : stream_files(session))
    idx.streams[name] = info_from_scan(name, scan_stream_file(session / (name + kStreamExtension)));
  return idx;
}

SessionIndex load_session_index(const fs::path& session, int* rebuilt) {
  if (!fs::is_directory(session))
    throw std::runtime_error("session folder " + session.string() + " does not exist");
  return index_except(session, {}, rebuilt);
}

void write_session_index(const fs::path& session, const SessionIndex& index) {
  write_file_atomic(session / kIndexFile, index.to_json().dump(2) + "\n");
}

// ---------------------------------------------------------------------------------------------
// StreamWriter

std::string RecoveryReport::summary() const {
  if (!existed) return "new stream";
  std::string s = "recovered " + std::to_string(recovered) + " records";
  if (truncated_bytes)
    s += ", truncated a torn tail of " + std::to_string(truncated_bytes) + " bytes";
  if (corrupt) s += ", " + std::to_string(corrupt) + " damaged regions skipped";
  return s;
}

StreamWriter::StreamWriter(fs::path file, std::string name, OpenMode mode, FlushPolicy flush)
    : file_(std::move(file)), flush_(flush) {
  std::error_code ec;
  const bool exists = fs::exists(file_, ec);
  const std::uint64_t size = exists ? fs::file_size(file_, ec) : 0;
  bool fresh = !exists || size == 0 || mode == OpenMode::Overwrite;
  info_.name = name;
  info_.file = file_.filename().string();
  if (!fresh) {
    const ScanResult s = scan_stream_file(file_);
    recovery_.existed = true;
    if (!s.header_ok) {
      if (s.records == 0 && size < kStreamHeaderBytes) {
        fresh = true;  // torn header: nothing recorded yet
      } else {
        throw std::runtime_error(file_.string() +
                                 " is not a cathflow stream file (bad header); refusing to "
                                 "append to it (set mode to overwrite to replace it)");
      }
    } else {
      if (mode == OpenMode::New && s.records > 0)
        throw std::runtime_error("stream '" + name + "' already has " + std::to_string(s.records) +
                                 " records in " + file_.string() +
                                 " (set the recorder's mode to append or overwrite, or choose "
                                 "another session folder)");
      recovery_.recovered = s.records;
      recovery_.corrupt = s.corrupt;
      if (s.torn_bytes > 0) {
        if (::truncate(file_.c_str(), static_cast<off_t>(s.valid_end)) != 0)
          throw std::runtime_error("cannot truncate the torn tail of " + file_.string() + ": " +
                                   errno_text());
        recovery_.truncated_bytes = s.torn_bytes;
      }
      info_ = info_from_scan(name, s);
      info_.bytes = s.valid_end;
    }
  }
  const int flags = O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (fresh ? O_TRUNC : 0);
  fd_ = ::open(file_.c_str(), flags, 0644);
  if (fd_ < 0)
    throw std::runtime_error("cannot open " + file_.string() + " for writing: " + errno_text());
  if (fresh) {
    const auto h = stream_header();
    write_all(h.data(), h.size());
    if (flush_ == FlushPolicy::Fsync) ::fsync(fd_);
    info_ = StreamInfo{};
    info_.name = name;
    info_.file = file_.filename().string();
    info_.bytes = h.size();
  }
}

StreamWriter::~StreamWriter() {
  try {
    close();
  } catch (...) {
  }
}

void StreamWriter::write_all(const std::uint8_t* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("cannot write to " + file_.string() + ": " + errno_text());
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

void StreamWriter::append(const StreamRecord& r) {
  if (fd_ < 0) throw std::runtime_error("stream " + file_.string() + " is closed");
  scratch_.clear();
  frame_record(r, scratch_);
  if (flush_ == FlushPolicy::Buffered) {
    pending_.insert(pending_.end(), scratch_.begin(), scratch_.end());
    if (pending_.size() >= (1u << 20)) flush();
  } else {
    write_all(scratch_.data(), scratch_.size());  // one write(2): kill -9 loses at most this one
    if (flush_ == FlushPolicy::Fsync) ::fsync(fd_);
  }
  info_.bytes += scratch_.size();
  ++info_.records;
  if (std::find(info_.types.begin(), info_.types.end(), r.type) == info_.types.end())
    info_.types.push_back(r.type);
  if (!info_.first_timestamp_ns) info_.first_timestamp_ns = r.timestamp_ns;
  info_.last_timestamp_ns = r.timestamp_ns;
  info_.max_seq = std::max(info_.max_seq, r.seq);
  if (r.set.in_set()) info_.max_set_id = std::max(info_.max_set_id, r.set.id);
}

void StreamWriter::flush() {
  if (fd_ < 0) return;
  if (!pending_.empty()) {
    write_all(pending_.data(), pending_.size());
    pending_.clear();
  }
  if (flush_ != FlushPolicy::Write) ::fsync(fd_);
}

void StreamWriter::close() {
  if (fd_ < 0) return;
  flush();
  ::close(fd_);
  fd_ = -1;
}

// ---------------------------------------------------------------------------------------------
// SessionWriter

namespace {
std::mutex g_sessions_mutex;
std::map<std::string, std::weak_ptr<SessionWriter>>& sessions() {
  static std::map<std::string, std::weak_ptr<SessionWriter>> m;
  return m;
}
}  // namespace

std::shared_ptr<SessionWriter> SessionWriter::open(const fs::path& folder) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (!fs::is_directory(folder))
    throw std::runtime_error("cannot create session folder " + folder.string() +
                             (ec ? ": " + ec.message() : std::string()));
  const std::string key = fs::weakly_canonical(fs::absolute(folder)).string();
  std::lock_guard lock(g_sessions_mutex);
  auto& slot = sessions()[key];
  if (auto s = slot.lock()) return s;
  std::shared_ptr<SessionWriter> s(new SessionWriter(fs::path(key)));
  slot = s;
  return s;
}

SessionWriter::SessionWriter(fs::path folder) : folder_(std::move(folder)) {}

SessionWriter::~SessionWriter() {
  try {
    for (auto& [n, w] : streams_) w->close();
    write_index();
  } catch (...) {
  }
}

StreamWriter& SessionWriter::open_stream(const std::string& name, OpenMode mode,
                                         FlushPolicy flush) {
  const fs::path file = stream_path(folder_, name);
  std::lock_guard lock(mutex_);
  if (streams_.count(name))
    throw std::runtime_error("stream '" + name + "' of session " + folder_.string() +
                             " is already being recorded by another node (give each recorder "
                             "its own stream name)");
  auto w = std::make_unique<StreamWriter>(file, name, mode, flush);
  StreamWriter& ref = *w;
  streams_[name] = std::move(w);
  closed_.erase(name);
  return ref;
}

void SessionWriter::append(const std::string& name, const StreamRecord& r) {
  std::lock_guard lock(mutex_);
  auto it = streams_.find(name);
  if (it == streams_.end()) throw std::logic_error("stream '" + name + "' is not open");
  it->second->append(r);
}

void SessionWriter::close_stream(const std::string& name) {
  std::lock_guard lock(mutex_);
  auto it = streams_.find(name);
  if (it == streams_.end()) return;
  it->second->close();
  closed_[name] = it->second->info();
  streams_.erase(it);
}

void SessionWriter::write_index() {
  std::lock_guard lock(mutex_);
  std::set<std::string> mine;
  for (const auto& [n, w] : streams_) mine.insert(n);
  for (const auto& [n, i] : closed_) mine.insert(n);
  SessionIndex idx = index_except(folder_, mine, nullptr);
  for (const auto& [n, w] : streams_) {
    w->flush();
    idx.streams[n] = w->info();
  }
  for (const auto& [n, i] : closed_) idx.streams[n] = i;
  write_session_index(folder_, idx);
}

}  // namespace cathflow::io
