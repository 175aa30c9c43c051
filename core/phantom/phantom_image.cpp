// cathflow/core/phantom/phantom_image.cpp — rasterising the analytic heart (see the header).
#include "core/phantom/phantom_image.hpp"

#include <tbb/blocked_range.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "core/sys/parallel.hpp"

namespace cathflow::phantom {

namespace {

std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::uint64_t fnv1a(const std::string& s, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// The heart tissues decide whether a voxel is mixed; air and body are one class for that purpose
// (the chest outline needs no anti-aliasing).
std::uint8_t mix_class(Tissue t) {
  return t == Tissue::Air || t == Tissue::Body ? 0 : static_cast<std::uint8_t>(t);
}

// Sub-samples per axis for a mixed voxel of the given spacing (about 0.4 mm apart, 3..24).
int subsamples(double spacing) {
  return std::clamp(static_cast<int>(std::ceil(spacing / 0.4)), 3, 24);
}

// Calls value(tissue) over the voxel grid of the model and returns sum-weighted voxel values:
// pure voxels take the value of their centre's tissue, mixed voxels (a tissue boundary crosses one
// of their 27 probe points at half-voxel spacing) the mean over a regular sub-sample lattice.
template <class ValueFn>
std::vector<float> rasterise(const HeartModel& m, int phase, ValueFn value) {
  const VolumeGeometry g = m.geometry();
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const Mat4& A = g.index_to_patient;
  const Vec3 o{A(0, 3), A(1, 3), A(2, 3)};
  const Vec3 cx{A(0, 0), A(1, 0), A(2, 0)}, cy{A(0, 1), A(1, 1), A(2, 1)},
      cz{A(0, 2), A(1, 2), A(2, 2)};
  auto point = [&](double i, double j, double k) { return o + cx * i + cy * j + cz * k; };

  // Probe lattice at half-voxel spacing: index (2i+1) is voxel i's centre.
  const int px = 2 * nx + 1, py = 2 * ny + 1, pz = 2 * nz + 1;
  std::vector<std::uint8_t> probe(static_cast<std::size_t>(px) * py * pz);
  cathflow::sys::parallel_for(
      tbb::blocked_range<int>(0, pz * py), [&](const tbb::blocked_range<int>& r) {
        for (int row = r.begin(); row != r.end(); ++row) {
          const int b = row % py, c = row / py;
          for (int a = 0; a < px; ++a)
            probe[(static_cast<std::size_t>(c) * py + b) * px + a] = static_cast<std::uint8_t>(
                m.tissue(phase, point(0.5 * a - 0.5, 0.5 * b - 0.5, 0.5 * c - 0.5)));
        }
      });

  const int sx = subsamples(g.spacing[0]), sy = subsamples(g.spacing[1]),
            sz = subsamples(g.spacing[2]);
  std::vector<float> out(g.voxel_count());
  cathflow::sys::parallel_for(
      tbb::blocked_range<int>(0, nz * ny), [&](const tbb::blocked_range<int>& r) {
        for (int row = r.begin(); row != r.end(); ++row) {
          const int j = row % ny, k = row / ny;
          for (int i = 0; i < nx; ++i) {
            auto at = [&](int a, int b, int c) {
              return probe[(static_cast<std::size_t>(2 * k + 1 + c) * py + (2 * j + 1 + b)) * px +
                           (2 * i + 1 + a)];
            };
            const Tissue centre = static_cast<Tissue>(at(0, 0, 0));
            const std::uint8_t cls = mix_class(centre);
            bool mixed = false;
            for (int c = -1; c <= 1 && !mixed; ++c)
              for (int b = -1; b <= 1 && !mixed; ++b)
                for (int a = -1; a <= 1 && !mixed; ++a)
                  mixed = mix_class(static_cast<Tissue>(at(a, b, c))) != cls;
            double v;
            if (!mixed) {
              v = value(centre, point(i, j, k));
            } else {
              double sum = 0;
              for (int c = 0; c < sz; ++c)
                for (int b = 0; b < sy; ++b)
                  for (int a = 0; a < sx; ++a) {
                    const Vec3 p = point(i - 0.5 + (a + 0.5) / sx, j - 0.5 + (b + 0.5) / sy,
                                         k - 0.5 + (c + 0.5) / sz);
                    sum += value(m.tissue(phase, p), p);
                  }
              v = sum / (sx * sy * sz);
            }
            out[g.index(i, j, k)] = static_cast<float>(v);
          }
        }
      });
  return out;
}

}  // namespace

namespace {

// Mean signal of every tissue class of the realistic phantom (index = Tissue value).
// Air, body, LV blood, LV wall, RV blood, RV wall, LA blood, aorta, papillary, valve, vessel
// wall, extra (stomach), lung, fat.
std::array<double, 14> patient_signals(const std::string& contrast) {
  if (contrast == "unenhanced")  // bright-blood SSFP: blood ~3x myocardium, fat and fluid bright
    return {0, 250, 620, 200, 600, 200, 600, 620, 200, 210, 190, 540, 30, 520};
  return {0, 140, 1000, 230, 950, 230, 980, 1000, 230, 250, 230, 850, 20, 420};
}

bool is_cavity(Tissue t) {
  return t == Tissue::LvBlood || t == Tissue::Papillary;
}

// Signal loss of the systolic outflow jet at heart point q (1 = none).
double flow_factor(const PhaseShape& s, const Vec3& q) {
  if (s.flow_void <= 0 || s.ao_radius <= 0) return 1.0;
  const Vec3 v = q - s.ao_base;
  const double sa = dot(v, s.ao_dir), d2 = std::max(0.0, dot(v, v) - sa * sa);
  auto ramp01 = [](double u) { return 0.5 * (1 - std::cos(M_PI * std::clamp(u, 0.0, 1.0))); };
  const double window = ramp01((sa + 12.0) / 10.0) * (1 - ramp01((sa - 25.0) / 15.0));
  const double w = 0.6 * s.ao_radius;
  return 1 - s.flow_void * window * std::exp(-d2 / (2 * w * w));
}

// The realistic rasteriser: each slice at its own state and shift. Voxels whose centre lies far
// from every heart structure take their centre's value; the others are probed on a coarse
// lattice (2 x 2 in plane, ~1 mm across the slab) and, when the probes disagree, averaged over a
// fine lattice (~0.4 mm in plane, ~0.5 mm across the slab). `image` (optional) gets the
// noise-free signal, `cavity` (optional) the voxel's LV cavity fraction.
void rasterise_patient(const HeartModel& m, int phase, bool shifted, std::vector<float>* image,
                       std::vector<float>* cavity) {
  const PhantomOptions& o = m.options();
  const VolumeGeometry g = m.geometry();
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const Mat4& A = g.index_to_patient;
  const Vec3 org{A(0, 3), A(1, 3), A(2, 3)};
  const Vec3 cx{A(0, 0), A(1, 0), A(2, 0)}, cy{A(0, 1), A(1, 1), A(2, 1)},
      cz{A(0, 2), A(1, 2), A(2, 2)};
  auto point = [&](double i, double j, double k) { return org + cx * i + cy * j + cz * k; };
  const std::array<double, 14> sig = patient_signals(o.contrast);
  const bool pv = o.partial_volume;
  const int zc = pv ? std::max(2, static_cast<int>(std::ceil(g.spacing[2] / 1.0))) : 1;
  const int zf = pv ? std::max(4, static_cast<int>(std::ceil(g.spacing[2] / 0.5))) : 1;
  const int sx = std::clamp(static_cast<int>(std::ceil(g.spacing[0] / 0.4)), 3, 24);
  const int sy = std::clamp(static_cast<int>(std::ceil(g.spacing[1] / 0.4)), 3, 24);
  const double margin = 0.5 * std::sqrt(g.spacing[0] * g.spacing[0] + g.spacing[1] * g.spacing[1] +
                                        g.spacing[2] * g.spacing[2]) +
                        1.0;
  if (image) image->assign(g.voxel_count(), 0.0f);
  if (cavity) cavity->assign(g.voxel_count(), 0.0f);
  cathflow::sys::parallel_for(
      tbb::blocked_range<int>(0, nz * ny), [&](const tbb::blocked_range<int>& r) {
        for (int row = r.begin(); row != r.end(); ++row) {
          const int j = row % ny, k = row / ny;
          const PhaseShape& s = m.slice_shape(phase, k);
          const Vec3 sh = shifted ? m.slice_shift_vector(k) : Vec3{0, 0, 0};
          auto sample = [&](const Vec3& p, double& value) {
            const Vec3 q = m.to_heart(p - sh);
            const Tissue t = m.tissue_at(s, q, p);
            if (image) {
              double v = sig[static_cast<std::size_t>(t)];
              if (v != 0) {
                v *= m.coil_field(p);
                if (t == Tissue::LvBlood || t == Tissue::AortaBlood) v *= flow_factor(s, q);
              }
              value = v;
            }
            return t;
          };
          for (int i = 0; i < nx; ++i) {
            const Vec3 pc = point(i, j, k);
            const Vec3 qc = m.to_heart(pc - sh);
            const bool near = qc.x > -70 - margin && qc.x < 75 + margin && qc.y > -70 - margin &&
                              qc.y < 75 + margin && qc.z > -45 - margin &&
                              qc.z < s.base_z + 62 + margin;
            double value = 0;
            double frac = 0;
            if (!near) {
              const Tissue t = sample(pc, value);
              frac = is_cavity(t) ? 1 : 0;
            } else {
              // Coarse probes.
              bool mixed = false;
              Tissue first = Tissue::Air;
              double vsum = 0;
              int ncav = 0, n = 0;
              for (int c = 0; c < zc; ++c)
                for (int b = 0; b < 2; ++b)
                  for (int a = 0; a < 2; ++a) {
                    const double dk = pv ? (c + 0.5) / zc - 0.5 : 0.0;
                    double v = 0;
                    const Tissue t =
                        sample(point(i - 0.25 + 0.5 * a, j - 0.25 + 0.5 * b, k + dk), v);
                    if (n == 0) first = t;
                    mixed = mixed || t != first;
                    vsum += v;
                    ncav += is_cavity(t);
                    ++n;
                  }
              if (!mixed) {
                value = vsum / n;
                frac = double(ncav) / n;
              } else {
                vsum = 0;
                ncav = 0;
                n = 0;
                for (int c = 0; c < zf; ++c)
                  for (int b = 0; b < sy; ++b)
                    for (int a = 0; a < sx; ++a) {
                      const double dk = pv ? (c + 0.5) / zf - 0.5 : 0.0;
                      double v = 0;
                      const Tissue t = sample(
                          point(i - 0.5 + (a + 0.5) / sx, j - 0.5 + (b + 0.5) / sy, k + dk), v);
                      vsum += v;
                      ncav += is_cavity(t);
                      ++n;
                    }
                value = vsum / n;
                frac = double(ncav) / n;
              }
            }
            if (image) (*image)[g.index(i, j, k)] = static_cast<float>(value);
            if (cavity) (*cavity)[g.index(i, j, k)] = static_cast<float>(frac);
          }
        }
      });
}

std::vector<std::uint8_t> threshold_half(const std::vector<float>& f) {
  std::vector<std::uint8_t> m(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) m[i] = f[i] >= 0.5f ? 1 : 0;
  return m;
}

void fill_cine(const HeartModel& model, int phase, Volume& v) {
  const PhantomOptions& o = model.options();
  CineInfo& c = v.cine;
  c.phase_index = phase;
  c.phase_count = model.phase_count();
  c.trigger_time_ms = model.trigger_time_ms(phase);
  if (o.hrv > 0) {  // the mean over the slices, as a DICOM reader reports it
    double t = 0;
    for (int k = 0; k < o.slices; ++k) t += model.slice_trigger_time_ms(phase, k);
    c.trigger_time_ms = t / o.slices;
  }
  c.nominal_interval_ms = model.nominal_interval_ms();
  c.cardiac_number_of_images = model.phase_count();
  c.heart_rate_bpm = o.heart_rate_bpm;
  c.patient_position = "HFS";
  c.series_uid = phantom_uid(o, "series");
  c.series_description =
      "cathflow phantom cine short axis (" + o.contrast + ", " + o.realism + " realism)";
  c.modality = "MR";
  c.manufacturer = "cathflow";
}

Volume render_patient(const HeartModel& model, int phase, CavityMasks* masks) {
  const PhantomOptions& o = model.options();
  Volume v;
  v.geom = model.geometry();
  std::vector<float> cav;
  rasterise_patient(model, phase, true, &v.voxels, masks ? &cav : nullptr);
  if (masks) {
    masks->image = threshold_half(cav);
    std::vector<float> corr;
    rasterise_patient(model, phase, false, nullptr, &corr);
    masks->corrected = threshold_half(corr);
  }
  const double sigma =
      patient_signals(o.contrast)[static_cast<std::size_t>(Tissue::LvBlood)] / o.snr;
  std::mt19937_64 rng(splitmix(o.seed * 0x100000001B3ull + static_cast<std::uint64_t>(phase) + 1));
  std::normal_distribution<double> n(0.0, sigma);
  for (float& x : v.voxels) {
    const double a = x + n(rng), b = n(rng);
    x = static_cast<float>(
        std::clamp(std::round(std::sqrt(a * a + b * b)), 0.0, double(kPhantomMaxValue)));
  }
  fill_cine(model, phase, v);
  return v;
}

}  // namespace

CavityMasks lv_cavity_masks(const HeartModel& model, int phase) {
  CavityMasks m;
  if (model.options().is_simple()) {
    m.image = threshold_half(lv_blood_fraction(model, phase));
    m.corrected = m.image;
    return m;
  }
  std::vector<float> f;
  rasterise_patient(model, phase, true, nullptr, &f);
  m.image = threshold_half(f);
  rasterise_patient(model, phase, false, nullptr, &f);
  m.corrected = threshold_half(f);
  return m;
}

nlohmann::ordered_json mask_to_rle(const std::vector<std::uint8_t>& mask, const VolumeGeometry& g) {
  if (mask.size() != g.voxel_count())
    throw std::invalid_argument("mask_to_rle: mask has " + std::to_string(mask.size()) +
                                " voxels, geometry " + std::to_string(g.voxel_count()));
  const std::size_t per = static_cast<std::size_t>(g.size[0]) * g.size[1];
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (int k = 0; k < g.size[2]; ++k) {
    nlohmann::ordered_json runs = nlohmann::ordered_json::array();
    const std::uint8_t* s = mask.data() + per * k;
    for (std::size_t i = 0; i < per;) {
      if (!s[i]) {
        ++i;
        continue;
      }
      std::size_t e = i;
      while (e < per && s[e]) ++e;
      runs.push_back(i);
      runs.push_back(e - i);
      i = e;
    }
    out.push_back(runs);
  }
  return out;
}

std::vector<std::uint8_t> mask_from_rle(const nlohmann::ordered_json& rle,
                                        const VolumeGeometry& g) {
  const std::size_t per = static_cast<std::size_t>(g.size[0]) * g.size[1];
  if (!rle.is_array() || rle.size() != static_cast<std::size_t>(g.size[2]))
    throw std::invalid_argument("mask_from_rle: expected an array of " + std::to_string(g.size[2]) +
                                " slices");
  std::vector<std::uint8_t> m(g.voxel_count(), 0);
  for (int k = 0; k < g.size[2]; ++k) {
    const auto& runs = rle[static_cast<std::size_t>(k)];
    if (!runs.is_array() || runs.size() % 2)
      throw std::invalid_argument("mask_from_rle: slice " + std::to_string(k) +
                                  ": expected [start, length, ...] pairs");
    for (std::size_t r = 0; r < runs.size(); r += 2) {
      const std::size_t a = runs[r].get<std::size_t>(), n = runs[r + 1].get<std::size_t>();
      if (a + n > per)
        throw std::invalid_argument("mask_from_rle: slice " + std::to_string(k) +
                                    ": run beyond the slice");
      std::fill_n(m.begin() + static_cast<std::ptrdiff_t>(per * k + a), n, std::uint8_t{1});
    }
  }
  return m;
}

double TissueSignals::of(Tissue t) const {
  switch (t) {
    case Tissue::Air:
      return air;
    case Tissue::Body:
      return body;
    case Tissue::LvBlood:
      return lv_blood;
    case Tissue::LvWall:
      return lv_wall;
    case Tissue::RvBlood:
      return rv_blood;
    case Tissue::RvWall:
      return rv_wall;
    default:
      return 0;  // realism tissues: see patient_signals
  }
}

TissueSignals tissue_signals(const std::string& contrast) {
  if (contrast == "unenhanced")  // SSFP-like: blood about twice the myocardium
    return TissueSignals{0, 320, 560, 280, 540, 280};
  return TissueSignals{0, 140, 1000, 230, 950, 230};  // contrast-enhanced: bright blood pool
}

double inhomogeneity(const PhantomOptions& o, const Vec3& p) {
  if (o.contrast != "unenhanced") return 1.0;
  // A surface coil anterior-left of the heart plus a weak left-right gradient: smooth, 0.7..1.3.
  const Vec3 coil{90.0, -150.0, -40.0};
  const Vec3 d = p - coil;
  const double r2 = dot(d, d);
  return 0.72 + 0.5 * std::exp(-r2 / (2 * 170.0 * 170.0)) + 0.0006 * (p.x - 28.0);
}

std::vector<float> lv_blood_fraction(const HeartModel& model, int phase) {
  return rasterise(model, phase,
                   [](Tissue t, const Vec3&) { return t == Tissue::LvBlood ? 1.0 : 0.0; });
}

Volume render_phase(const HeartModel& model, int phase, CavityMasks* masks) {
  if (!model.options().is_simple()) return render_patient(model, phase, masks);
  if (masks) *masks = lv_cavity_masks(model, phase);
  const PhantomOptions& o = model.options();
  const TissueSignals sig = tissue_signals(o.contrast);
  Volume v;
  v.geom = model.geometry();
  v.voxels = rasterise(model, phase, [&](Tissue t, const Vec3& p) {
    const double s = sig.of(t);
    return s == 0 ? 0.0 : s * inhomogeneity(o, p);
  });
  // Rician noise: magnitude of (signal + n1, n2), n ~ N(0, sigma), sigma = blood signal / SNR.
  const double sigma = sig.lv_blood / o.snr;
  std::mt19937_64 rng(splitmix(o.seed * 0x100000001B3ull + static_cast<std::uint64_t>(phase) + 1));
  std::normal_distribution<double> n(0.0, sigma);
  for (float& x : v.voxels) {
    const double a = x + n(rng), b = n(rng);
    x = static_cast<float>(
        std::clamp(std::round(std::sqrt(a * a + b * b)), 0.0, double(kPhantomMaxValue)));
  }
  CineInfo& c = v.cine;
  c.phase_index = phase;
  c.phase_count = model.phase_count();
  c.trigger_time_ms = model.trigger_time_ms(phase);
  c.nominal_interval_ms = model.nominal_interval_ms();
  c.cardiac_number_of_images = model.phase_count();
  c.heart_rate_bpm = o.heart_rate_bpm;
  c.patient_position = "HFS";
  c.series_uid = phantom_uid(o, "series");
  c.series_description = "cathflow phantom cine short axis (" + o.contrast + ")";
  c.modality = "MR";
  c.manufacturer = "cathflow";
  return v;
}

std::string phantom_uid(const PhantomOptions& o, const std::string& what) {
  const std::string key = o.to_json().dump() + "|" + what;
  const std::uint64_t hi = splitmix(fnv1a(key)) | (1ull << 63);
  const std::uint64_t lo = splitmix(fnv1a(key, 0xCBF29CE484222325ull ^ 0x5bd1e995ull));
  unsigned __int128 v = (static_cast<unsigned __int128>(hi) << 64) | lo;
  std::string digits;
  while (v > 0) {
    digits.push_back(static_cast<char>('0' + static_cast<int>(v % 10)));
    v /= 10;
  }
  std::reverse(digits.begin(), digits.end());
  return "2.25." + digits;
}

}  // namespace cathflow::phantom
