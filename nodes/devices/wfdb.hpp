// nodes/devices/wfdb.hpp — reading PhysioNet WFDB records: headers (.hea), signal files
// (formats 212, 16 and 80) and MIT-format annotation files (.atr, .qrs, ...).
//
// The functions take text or byte buffers (plus the file name used in messages) so that they can
// be fuzzed; the *_file() helpers only read the file and call them. Every problem is a WfdbError
// whose message names the file, the line (headers) or byte offset (binary files), the field, what
// was expected and what was found. Nothing here crashes on bad input: sizes are checked before
// any allocation or access.
//
// Format references (PhysioNet WFDB documentation, "header(5)", "signal(5)", "annot(5)"):
// - record line:  name[/nseg] nsig [freq[/cfreq[(base)]] [nsamp [time [date]]]]
// - signal line:  file format[xspf][:skew][+offset] [gain[(baseline)][/units] [adcres [adczero
//                 [initval [checksum [blocksize [description]]]]]]]
// - lines starting with '#' are comments (kept in Header::comments); blank lines are ignored.
// - physical value = (adc - baseline) / gain; baseline defaults to adczero, gain 0 means
//   uncalibrated (200 adu per unit assumed, as the WFDB library does).
// - checksum: the 16-bit sum of all samples of the signal; initval: its first sample.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace cathflow::devices::wfdb {

/// A problem in a WFDB file: where (file, line or byte offset, field), what was expected and
/// what was found. what() is the full sentence.
class WfdbError : public std::runtime_error {
 public:
  WfdbError(std::string file, long line, std::string field, std::string expected,
            std::string found);
  const std::string& file() const { return file_; }
  long line() const { return line_; }  // header line (1-based) or byte offset; -1 when none
  const std::string& field() const { return field_; }
  const std::string& expected() const { return expected_; }
  const std::string& found() const { return found_; }

 private:
  std::string file_, field_, expected_, found_;
  long line_ = -1;
};

struct SignalSpec {
  std::string file_name;  // signal file, relative to the header's folder
  int format = 0;         // 212, 16 or 80
  int samples_per_frame = 1;
  int skew = 0;
  long byte_offset = 0;
  double gain = 200;  // adu per physical unit
  bool gain_given = false;
  double baseline = 0;  // adu corresponding to 0 physical units
  std::string units = "mV";
  int adc_resolution = 0;  // bits, 0 = not given
  int adc_zero = 0;
  int initial_value = 0;
  bool has_initial_value = false;
  int checksum = 0;
  bool has_checksum = false;
  int block_size = 0;
  std::string description;  // signal (lead) name
  long header_line = 0;     // where it was declared

  /// Physical value in millivolts of one ADC sample (uV and V units are converted).
  double to_millivolts(int adc) const;
};

struct Header {
  std::string file;  // as given to the parser, for messages
  std::string record_name;
  int num_signals = 0;
  double sampling_frequency = 250;  // Hz (WFDB's default when absent)
  double counter_frequency = 0;
  double base_counter = 0;
  long num_samples = 0;  // per signal, 0 = unknown (read to the end of the file)
  std::string base_time, base_date;
  std::vector<SignalSpec> signals;
  std::vector<std::string> comments;  // text after '#', without the '#'

  /// Index of the signal with this description, or -1.
  int find_signal(std::string_view description) const;
};

/// Parses header text. `file` names the source in errors.
Header parse_header(std::string_view text, const std::string& file);
Header read_header_file(const std::filesystem::path& hea);

/// Decodes one signal file (all the signals stored in it, interleaved). `group` holds the
/// indices (into header.signals) of the signals in this file, in header order; they share the
/// format. Returns [k][i]: the ADC samples of group[k]. Verifies the initial value and, when the
/// header gives the number of samples, the length and checksum.
std::vector<std::vector<int>> decode_signal_file(const Header& header, std::span<const int> group,
                                                 std::span<const std::uint8_t> bytes,
                                                 const std::string& file);

/// A whole record: ADC samples of every signal, [signal][i].
struct Record {
  Header header;
  std::vector<std::vector<int>> adc;
  std::size_t length() const { return adc.empty() ? 0 : adc[0].size(); }
};
/// Reads `name.hea` and its signal files (in the header's folder).
Record read_record(const std::filesystem::path& hea);

// ---------------------------------------------------------------------------------------------
// Annotations (MIT format, annot(5)).

struct Annotation {
  long sample = 0;  // time as a sample number
  int code = 0;     // annotation code (1 = NORMAL ...; see is_beat())
  int subtype = 0;
  int chan = 0;
  int num = 0;
  std::string aux;  // auxiliary text (rhythm labels such as "(N")
};

/// Decodes an MIT-format annotation file.
std::vector<Annotation> parse_annotations(std::span<const std::uint8_t> bytes,
                                          const std::string& file);
std::vector<Annotation> read_annotation_file(const std::filesystem::path& path);

/// True for the QRS (beat) annotation codes of the WFDB library's isqrs() table.
bool is_beat(int code);
/// The one-character mnemonic of a code ("N", "V", "A", "+" ...), "?" when unknown.
std::string_view code_mnemonic(int code);

/// Reads a whole file into bytes; throws WfdbError naming the file when it cannot.
std::vector<std::uint8_t> read_bytes(const std::filesystem::path& path);

}  // namespace cathflow::devices::wfdb
