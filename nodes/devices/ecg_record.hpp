// nodes/devices/ecg_record.hpp — a whole ECG record in memory (all leads, millivolts), loaded
// from a WFDB record, a DICOM 12-lead ECG Waveform object (DCMTK) or a CSV file, and the choice
// of one lead by 0-based index or by name. Used by devices.EcgFile; independent of the graph.
//
// CSV: one row per sample, comma-separated, '#' starts a comment line. An optional first row of
// names gives the lead names; if the first column is named `time`, `time_s` or `t` it holds the
// sample times in seconds (uniform to 1 %, giving the sample rate), otherwise the sample rate
// must be given. Values are millivolts.
// DICOM: the first multiplex group of the Waveform Sequence (5400,0100) (the rhythm strip),
// 16-bit signed or unsigned samples, channel names from the Channel Source Sequence's code
// meaning ("Lead I (Einthoven)" -> "I"), value = raw × sensitivity × correction + baseline, in
// the sensitivity's units (uV or mV, converted to mV).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace cathflow::devices {

struct EcgRecord {
  std::string source;  // file it came from
  double sample_rate_hz = 0;
  std::vector<std::string> leads;
  std::vector<std::vector<float>> samples;  // [lead][i], millivolts
  std::size_t length() const { return samples.empty() ? 0 : samples[0].size(); }
  /// Index of a lead given as a 0-based index ("1") or a name ("MLII", "II"); throws
  /// std::runtime_error listing the leads when there is no such lead.
  std::size_t lead_index(const std::string& lead) const;
};

enum class EcgFormat { Auto, Wfdb, Dicom, Csv };

/// Throws std::runtime_error (wfdb::WfdbError for WFDB problems) naming the file and the problem.
EcgRecord load_wfdb_ecg(const std::filesystem::path& hea);
EcgRecord load_dicom_ecg(const std::filesystem::path& dcm);
/// `sample_rate_hz` is used when the CSV has no time column (0 = none given).
EcgRecord parse_csv_ecg(const std::string& text, const std::string& file, double sample_rate_hz);
EcgRecord load_csv_ecg(const std::filesystem::path& csv, double sample_rate_hz);
/// By extension for Auto: .hea (or no extension with a .hea beside it) WFDB, .dcm DICOM, .csv CSV.
EcgRecord load_ecg(const std::filesystem::path& path, EcgFormat format, double csv_rate_hz);

/// "Lead I (Einthoven)" -> "I", "Lead aVR" -> "aVR", other names unchanged.
std::string short_lead_name(const std::string& code_meaning);

}  // namespace cathflow::devices
