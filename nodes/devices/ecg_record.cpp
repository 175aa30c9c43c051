// nodes/devices/ecg_record.cpp — loading ECG records from WFDB, DICOM Waveform and CSV files
// (see ecg_record.hpp).
#include "nodes/devices/ecg_record.hpp"

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcitem.h>
#include <dcmtk/dcmdata/dcsequen.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "nodes/devices/wfdb.hpp"

namespace cathflow::devices {

namespace {
[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw std::runtime_error(file + ": " + what);
}

std::string trim(std::string s) {
  const auto a = s.find_first_not_of(" \t\r\n\"");
  const auto b = s.find_last_not_of(" \t\r\n\"");
  return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}
}  // namespace

std::size_t EcgRecord::lead_index(const std::string& lead) const {
  std::size_t idx = 0;
  const std::string t = trim(lead);
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), idx);
  std::string list;
  for (std::size_t i = 0; i < leads.size(); ++i)
    list += (i ? ", " : "") + std::to_string(i) + " '" + leads[i] + "'";
  if (!t.empty() && ec == std::errc() && p == t.data() + t.size()) {
    if (idx < leads.size()) return idx;
    throw std::runtime_error(source + ": lead: expected an index below " +
                             std::to_string(leads.size()) + " or a lead name (" + list +
                             "), found " + t);
  }
  for (std::size_t i = 0; i < leads.size(); ++i)
    if (leads[i] == t) return i;
  throw std::runtime_error(source + ": lead: expected a 0-based index or one of the leads (" +
                           list + "), found '" + t + "'");
}

std::string short_lead_name(const std::string& code_meaning) {
  std::string s = code_meaning;
  if (auto p = s.find(" ("); p != std::string::npos) s = s.substr(0, p);
  if (s.rfind("Lead ", 0) == 0) s = s.substr(5);
  return trim(s);
}

EcgRecord load_wfdb_ecg(const std::filesystem::path& hea) {
  const wfdb::Record r = wfdb::read_record(hea);
  EcgRecord e;
  e.source = hea.string();
  e.sample_rate_hz = r.header.sampling_frequency;
  for (std::size_t k = 0; k < r.header.signals.size(); ++k) {
    const auto& s = r.header.signals[k];
    e.leads.push_back(s.description.empty() ? "signal " + std::to_string(k) : s.description);
    std::vector<float> v(r.adc[k].size());
    // WFDB marks missing samples with the format's most negative value; hold the last one.
    const int invalid = s.format == 212 ? -2048 : s.format == 16 ? -32768 : -128;
    float last = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (r.adc[k][i] != invalid) last = static_cast<float>(s.to_millivolts(r.adc[k][i]));
      v[i] = last;
    }
    e.samples.push_back(std::move(v));
  }
  if (e.leads.empty()) fail(e.source, "signals: expected at least one signal, found none");
  return e;
}

EcgRecord load_dicom_ecg(const std::filesystem::path& dcm) {
  const std::string file = dcm.string();
  DcmFileFormat ff;
  OFCondition st = ff.loadFile(file.c_str());
  if (st.bad()) fail(file, std::string("expected a readable DICOM file, found: ") + st.text());
  DcmDataset* ds = ff.getDataset();
  DcmSequenceOfItems* wf = nullptr;
  if (ds->findAndGetSequence(DCM_WaveformSequence, wf).bad() || wf == nullptr || wf->card() == 0)
    fail(file, "Waveform Sequence (5400,0100): expected a DICOM ECG Waveform object, found none");
  DcmItem* g = wf->getItem(0);
  Uint16 nch = 0, bits = 0;
  Uint32 nsamp = 0;
  Float64 fs = 0;
  OFString interp;
  if (g->findAndGetUint16(DCM_NumberOfWaveformChannels, nch).bad() || nch == 0)
    fail(file, "Number of Waveform Channels (003a,0005): expected > 0, found none");
  if (g->findAndGetUint32(DCM_NumberOfWaveformSamples, nsamp).bad() || nsamp == 0)
    fail(file, "Number of Waveform Samples (003a,0010): expected > 0, found none");
  if (g->findAndGetFloat64(DCM_SamplingFrequency, fs).bad() || !(fs > 0))
    fail(file, "Sampling Frequency (003a,001a): expected > 0 Hz, found none");
  if (g->findAndGetUint16(DCM_WaveformBitsAllocated, bits).bad() || bits != 16)
    fail(file, "Waveform Bits Allocated (5400,1004): expected 16, found " + std::to_string(bits));
  g->findAndGetOFString(DCM_WaveformSampleInterpretation, interp);
  if (interp != "SS" && interp != "US")
    fail(file, "Waveform Sample Interpretation (5400,1006): expected SS or US, found '" +
                   std::string(interp.c_str()) + "'");
  DcmSequenceOfItems* chdef = nullptr;
  if (g->findAndGetSequence(DCM_ChannelDefinitionSequence, chdef).bad() || chdef == nullptr ||
      chdef->card() != nch)
    fail(file, "Channel Definition Sequence (003a,0200): expected " + std::to_string(nch) +
                   " items, found " + std::to_string(chdef ? chdef->card() : 0));
  const Uint16* data = nullptr;
  unsigned long count = 0;
  if (g->findAndGetUint16Array(DCM_WaveformData, data, &count).bad() || data == nullptr)
    fail(file, "Waveform Data (5400,1010): expected sample data, found none");
  if (count < static_cast<unsigned long>(nch) * nsamp)
    fail(file, "Waveform Data (5400,1010): expected " + std::to_string(nch * nsamp) +
                   " samples (channels x samples), found " + std::to_string(count));
  EcgRecord e;
  e.source = file;
  e.sample_rate_hz = fs;
  for (Uint16 c = 0; c < nch; ++c) {
    DcmItem* ch = chdef->getItem(c);
    std::string name = "channel " + std::to_string(c);
    DcmSequenceOfItems* src = nullptr;
    if (ch->findAndGetSequence(DCM_ChannelSourceSequence, src).good() && src && src->card() > 0) {
      OFString meaning;
      if (src->getItem(0)->findAndGetOFString(DCM_CodeMeaning, meaning).good())
        name = short_lead_name(meaning.c_str());
    }
    Float64 sens = 1, corr = 1, base = 0;
    ch->findAndGetFloat64(DCM_ChannelSensitivity, sens);
    ch->findAndGetFloat64(DCM_ChannelSensitivityCorrectionFactor, corr);
    ch->findAndGetFloat64(DCM_ChannelBaseline, base);
    double to_mv = 1e-3;  // DICOM ECGs are usually in uV
    DcmSequenceOfItems* units = nullptr;
    if (ch->findAndGetSequence(DCM_ChannelSensitivityUnitsSequence, units).good() && units &&
        units->card() > 0) {
      OFString cv;
      units->getItem(0)->findAndGetOFString(DCM_CodeValue, cv);
      if (cv == "mV")
        to_mv = 1;
      else if (cv == "uV")
        to_mv = 1e-3;
      else if (cv == "V")
        to_mv = 1e3;
      else
        fail(file, "Channel Sensitivity Units (003a,0211) of channel " + std::to_string(c) +
                       ": expected uV, mV or V, found '" + std::string(cv.c_str()) + "'");
    }
    std::vector<float> v(nsamp);
    for (Uint32 i = 0; i < nsamp; ++i) {
      const Uint16 raw = data[static_cast<std::size_t>(i) * nch + c];
      const double x = interp == "SS" ? static_cast<double>(static_cast<Sint16>(raw)) : raw;
      v[i] = static_cast<float>((x * sens * corr + base) * to_mv);
    }
    e.leads.push_back(name);
    e.samples.push_back(std::move(v));
  }
  return e;
}

EcgRecord parse_csv_ecg(const std::string& text, const std::string& file, double sample_rate_hz) {
  EcgRecord e;
  e.source = file;
  std::istringstream in(text);
  std::string line;
  long line_no = 0;
  bool have_names = false, time_col = false;
  std::vector<double> times;
  std::size_t ncols = 0;
  auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string cur;
    for (char c : l) {
      if (c == ',' || c == ';' || c == '\t') {
        out.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    out.push_back(cur);
    return out;
  };
  auto num = [](const std::string& s, double& v) {
    const std::string t = trim(s);
    if (t.empty()) return false;
    const char* b = t.data() + (t[0] == '+' ? 1 : 0);
    auto [p, ec] = std::from_chars(b, t.data() + t.size(), v);
    return ec == std::errc() && p == t.data() + t.size() && std::isfinite(v);
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    auto cols = split(line);
    if (ncols == 0) {
      double dummy;
      bool numeric = true;
      for (auto& c : cols) numeric = numeric && num(c, dummy);
      ncols = cols.size();
      if (!numeric) {
        have_names = true;
        const std::string c0 = trim(cols[0]);
        time_col = c0 == "time" || c0 == "time_s" || c0 == "t";
        for (std::size_t i = time_col ? 1 : 0; i < cols.size(); ++i)
          e.leads.push_back(trim(cols[i]));
        if (e.leads.empty())
          fail(file + ":" + std::to_string(line_no),
               "expected at least one lead column, found none");
        e.samples.resize(e.leads.size());
        continue;
      }
      for (std::size_t i = 0; i < cols.size(); ++i) e.leads.push_back("lead " + std::to_string(i));
      e.samples.resize(e.leads.size());
    }
    if (cols.size() != ncols)
      fail(file + ":" + std::to_string(line_no),
           "expected " + std::to_string(ncols) + " columns, found " + std::to_string(cols.size()));
    for (std::size_t i = 0; i < cols.size(); ++i) {
      double v;
      if (!num(cols[i], v))
        fail(file + ":" + std::to_string(line_no) + ": column " + std::to_string(i + 1),
             "expected a number, found '" + trim(cols[i]) + "'");
      if (time_col && i == 0)
        times.push_back(v);
      else
        e.samples[i - (time_col ? 1 : 0)].push_back(static_cast<float>(v));
    }
  }
  (void)have_names;
  if (e.length() == 0) fail(file, "expected at least one row of samples, found none");
  if (time_col) {
    if (times.size() < 2) fail(file, "time column: expected at least two samples, found one");
    const double dt = (times.back() - times.front()) / static_cast<double>(times.size() - 1);
    if (!(dt > 0))
      fail(file, "time column: expected increasing times, found a step of " + std::to_string(dt));
    for (std::size_t i = 1; i < times.size(); ++i) {
      const double step = times[i] - times[i - 1];
      if (std::abs(step - dt) > 0.01 * dt)
        fail(file, "time column, row " + std::to_string(i + 1) + ": expected uniform steps of " +
                       std::to_string(dt) + " s (1 %), found " + std::to_string(step) + " s");
    }
    e.sample_rate_hz = 1.0 / dt;
  } else {
    if (!(sample_rate_hz > 0))
      fail(file,
           "sample rate: expected a `time` column or the sample_rate_hz param, found neither");
    e.sample_rate_hz = sample_rate_hz;
  }
  return e;
}

EcgRecord load_csv_ecg(const std::filesystem::path& csv, double sample_rate_hz) {
  std::ifstream in(csv, std::ios::binary);
  if (!in) fail(csv.string(), "expected a readable file, found it cannot be opened");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_csv_ecg(ss.str(), csv.string(), sample_rate_hz);
}

EcgRecord load_ecg(const std::filesystem::path& path, EcgFormat format, double csv_rate_hz) {
  std::filesystem::path p = path;
  if (format == EcgFormat::Auto) {
    const std::string ext = p.extension().string();
    if (ext == ".hea" || ext == ".dat")
      format = EcgFormat::Wfdb;
    else if (ext == ".dcm")
      format = EcgFormat::Dicom;
    else if (ext == ".csv" || ext == ".txt")
      format = EcgFormat::Csv;
    else if (ext.empty() && std::filesystem::exists(std::filesystem::path(p.string() + ".hea")))
      format = EcgFormat::Wfdb;
    else
      fail(p.string(),
           "format: expected a .hea/.dat (WFDB), .dcm (DICOM) or .csv file, found "
           "extension '" +
               ext + "' (set the format param)");
  }
  if (format == EcgFormat::Wfdb) {
    if (p.extension() == ".dat") p.replace_extension(".hea");
    if (p.extension() != ".hea") p = std::filesystem::path(p.string() + ".hea");
    if (!std::filesystem::exists(p)) fail(p.string(), "expected a WFDB header, found no such file");
    return load_wfdb_ecg(p);
  }
  if (!std::filesystem::exists(p)) fail(p.string(), "expected a file, found no such file");
  if (format == EcgFormat::Dicom) return load_dicom_ecg(p);
  return load_csv_ecg(p, csv_rate_hz);
}

}  // namespace cathflow::devices
