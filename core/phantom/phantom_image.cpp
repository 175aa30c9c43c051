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
  }
  return 0;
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

Volume render_phase(const HeartModel& model, int phase) {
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
