// bench/registration_tre — end-to-end 2-D target registration error (TRE) of a simulated XMR
// procedure, the figure the paper quotes (about 2 mm).
//
// Targets: points on the phantom's LV blood-pool surface (core/phantom, every phase), in patient
// coordinates. Chain: phantom MRI geometry -> patient -> MR table -> X-ray table -> C-arm ->
// pixels, with the simulated suite of nodes/registration/simulation.hpp (tracker marker tools
// about a metre from the heart). Noise: each marker of the table and C-arm tools is measured with
// Gaussian noise (sigma per axis), the tool poses are the least-squares rigid fits, and the
// chain is recomposed from the noisy poses. TRE = distance between a target's pixel through the
// true and through the noisy chain, back-projected to the isocentre plane (px x spacing x SOD /
// SID), in mm. Printed: mean, p50, p95, max over targets x trials, per C-arm view.
//
// Peer: OpenCV's cv::projectPoints projecting the same targets with the same pose and intrinsics
// (the detector-side mirror undone), in the same run: the largest disagreement (px) and the time
// ratio.
//
// Usage: bench_registration_tre [trials per view (default 400)] [tracker accuracy, mm (default
// 0.25)]
//
// Two readings of the tracker accuracy are printed: model A takes it as the 3-D RMS error of a
// marker (how optical trackers specify it; sigma per axis = figure / sqrt(3)), model B as the
// per-axis sigma (pessimistic). Each also shows the TRE with only the table's or only the
// C-arm's tool noisy.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <random>
#include <string>
#include <vector>

#include "core/phantom/phantom_model.hpp"
#include "nodes/registration/carm.hpp"
#include "nodes/registration/chain.hpp"
#include "nodes/registration/rigid.hpp"
#include "nodes/registration/simulation.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

using Clock = std::chrono::steady_clock;

// Points on the LV blood-pool surface (the ellipsoid patch below the base plane) of every phase.
std::vector<Vec3> phantom_lv_points(const phantom::HeartModel& model, int per_phase) {
  std::vector<Vec3> pts;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int ph = 0; ph < model.phase_count(); ++ph) {
    const phantom::PhaseShape& s = model.shape(ph);
    int kept = 0;
    for (int i = 0; kept < per_phase && i < per_phase * 20; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / (per_phase * 2);
      if (z < -1) break;
      const double r = std::sqrt(std::max(0.0, 1.0 - z * z)), phi = golden * i;
      const Vec3 q = s.lv_blood.centre + Vec3{s.lv_blood.semi_axes.x * r * std::cos(phi),
                                              s.lv_blood.semi_axes.y * r * std::sin(phi),
                                              s.lv_blood.semi_axes.z * z};
      if (q.z > s.base_z) continue;
      pts.push_back(model.to_patient(q));
      ++kept;
    }
  }
  return pts;
}

struct Stats {
  double mean = 0, p50 = 0, p95 = 0, max = 0;
};
Stats stats(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  auto q = [&](double f) {
    return v[static_cast<std::size_t>(f * static_cast<double>(v.size() - 1))];
  };
  s.p50 = q(0.5);
  s.p95 = q(0.95);
  s.max = v.back();
  return s;
}

// The rigid patient -> carm part of the chain.
Transform patient_to_carm(const SimulatedSuite& s, const Transform& table_pose,
                          const Transform& carm_pose) {
  auto links = suite_chain(s, table_pose, carm_pose);
  links.erase(links.begin());  // start at 'patient'
  return compose_chain(links);
}

struct PeerResult {
  double max_diff_px = 0;
  double ours_ns_per_point = 0, opencv_ns_per_point = 0;
};

PeerResult compare_with_opencv(const SimulatedSuite& s, const std::vector<Vec3>& pts) {
  const Projection p = suite_projection(s, s.table_pose, s.carm_pose);
  const Mat4 m = patient_to_carm(s, s.table_pose, s.carm_pose).matrix;
  const CArmAxes ax = carm_axes(s.carm.primary_angle_deg, s.carm.secondary_angle_deg);
  const Vec3 src = source_position(s.carm);
  // OpenCV camera rows (-u, v, d) (proper rotation), applied to (X_carm - source).
  const Vec3 rows[3] = {-ax.u, ax.v, ax.d};
  cv::Matx33d R;
  cv::Vec3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c)
      R(r, c) = rows[r].x * m(0, c) + rows[r].y * m(1, c) + rows[r].z * m(2, c);
    t[r] = dot(rows[r], Vec3{m(0, 3), m(1, 3), m(2, 3)} - src);
  }
  cv::Mat rvec;
  cv::Rodrigues(R, rvec);
  const auto pp = s.carm.principal_point_or_centre();
  const double fu = s.carm.source_to_image_mm / s.carm.pixel_spacing_mm[0];
  const double fv = s.carm.source_to_image_mm / s.carm.pixel_spacing_mm[1];
  const cv::Matx33d K(fu, 0, pp[0], 0, fv, pp[1], 0, 0, 1);
  std::vector<cv::Point3d> obj;
  for (const auto& x : pts) obj.emplace_back(x.x, x.y, x.z);
  std::vector<cv::Point2d> img;
  std::vector<std::array<double, 2>> ours(pts.size());

  PeerResult r;
  const int reps = 200;
  auto t0 = Clock::now();
  for (int k = 0; k < reps; ++k)
    for (std::size_t i = 0; i < pts.size(); ++i) ours[i] = p.project(pts[i]);
  auto t1 = Clock::now();
  for (int k = 0; k < reps; ++k) cv::projectPoints(obj, rvec, cv::Mat(t), K, cv::noArray(), img);
  auto t2 = Clock::now();
  const double n = static_cast<double>(reps) * static_cast<double>(pts.size());
  r.ours_ns_per_point = std::chrono::duration<double, std::nano>(t1 - t0).count() / n;
  r.opencv_ns_per_point = std::chrono::duration<double, std::nano>(t2 - t1).count() / n;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double u_cv = 2 * pp[0] - img[i].x;  // undo the mirror
    r.max_diff_px =
        std::max({r.max_diff_px, std::abs(u_cv - ours[i][0]), std::abs(img[i].y - ours[i][1])});
  }
  return r;
}

enum class Noisy { Both, TableOnly, CarmOnly };

struct ViewResult {
  std::string view;
  Stats tre2d, tre3d;
  std::vector<double> all2d;
};

// TRE over `trials` noisy trackings of one view.
ViewResult run_view(const phantom::HeartModel& model, const Vec3& heart,
                    const std::vector<Vec3>& targets, std::array<double, 2> view, double sigma,
                    int trials, Noisy which) {
  const SimulatedSuite s = make_simulated_suite(model.geometry(), heart, view[0], view[1]);
  const Projection truth = suite_projection(s, s.table_pose, s.carm_pose);
  const Transform truth3d = patient_to_carm(s, s.table_pose, s.carm_pose);
  std::vector<std::array<double, 2>> truth_px(targets.size());
  for (std::size_t i = 0; i < targets.size(); ++i) truth_px[i] = truth.project(targets[i]);
  const double mm_per_px = pixel_size_at_isocentre_mm(truth);
  std::mt19937_64 rng(20261213u + static_cast<unsigned>(view[0] * 7 + view[1]));
  std::vector<double> tre, tre3;
  tre.reserve(targets.size() * static_cast<std::size_t>(trials));
  for (int k = 0; k < trials; ++k) {
    const Transform tp =
        which == Noisy::CarmOnly
            ? s.table_pose
            : simulate_tracked_pose(s.table_pose, s.table_tool_markers, sigma, rng);
    const Transform cp = which == Noisy::TableOnly
                             ? s.carm_pose
                             : simulate_tracked_pose(s.carm_pose, s.carm_tool_markers, sigma, rng);
    const Projection noisy = suite_projection(s, tp, cp);
    const Transform noisy3d = patient_to_carm(s, tp, cp);
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const auto q = noisy.project(targets[i]);
      tre.push_back(std::hypot(q[0] - truth_px[i][0], q[1] - truth_px[i][1]) * mm_per_px);
      if (i % 16 == 0) tre3.push_back(norm(noisy3d.apply(targets[i]) - truth3d.apply(targets[i])));
    }
  }
  ViewResult r;
  r.view = clinical_angles(view[0], view[1]);
  r.tre2d = stats(tre);
  r.tre3d = stats(tre3);
  r.all2d = std::move(tre);
  return r;
}

void print_row(const std::string& label, const Stats& st, const Stats* st3) {
  std::printf("  %-24s %8.3f %8.3f %8.3f %8.3f", label.c_str(), st.mean, st.p50, st.p95, st.max);
  if (st3) std::printf("   [3-D %.3f / %.3f]", st3->mean, st3->p95);
  std::printf("\n");
}

// One noise model over every view; returns the all-view statistics.
Stats run_model(const phantom::HeartModel& model, const Vec3& heart,
                const std::vector<Vec3>& targets, double sigma, int trials, const char* title) {
  static const std::vector<std::array<double, 2>> views = {
      {0, 0}, {30, 15}, {-32, 2}, {90, 0}, {-30, -20}};
  std::printf("%s: marker noise sigma %.4g mm per axis (%.4g mm 3-D RMS), %d trials per view\n",
              title, sigma, sigma * std::sqrt(3.0), trials);
  std::printf("  %-24s %8s %8s %8s %8s   %s\n", "view", "mean", "p50", "p95", "max",
              "(2-D TRE, mm at the isocentre plane; [3-D TRE mean / p95])");
  std::vector<double> all;
  for (const auto& v : views) {
    ViewResult r = run_view(model, heart, targets, v, sigma, trials, Noisy::Both);
    print_row(r.view, r.tre2d, &r.tre3d);
    all.insert(all.end(), r.all2d.begin(), r.all2d.end());
  }
  const Stats sa = stats(all);
  print_row("all views", sa, nullptr);
  // Which tool's noise dominates (all views).
  for (const Noisy which : {Noisy::TableOnly, Noisy::CarmOnly}) {
    std::vector<double> part;
    for (const auto& v : views) {
      ViewResult r = run_view(model, heart, targets, v, sigma, std::max(1, trials / 4), which);
      part.insert(part.end(), r.all2d.begin(), r.all2d.end());
    }
    print_row(which == Noisy::TableOnly ? "  table noise only" : "  C-arm noise only", stats(part),
              nullptr);
  }
  std::printf("  goal 2 mm: mean %.3f mm (%s), p95 %.3f mm (%s)\n\n", sa.mean,
              sa.mean <= 2 ? "met" : "NOT met", sa.p95, sa.p95 <= 2 ? "met" : "NOT met");
  return sa;
}

}  // namespace

int main(int argc, char** argv) {
  const int trials = argc > 1 ? std::max(1, std::atoi(argv[1])) : 400;
  const double rms3d = argc > 2 ? std::atof(argv[2]) : 0.25;

  phantom::PhantomOptions opt;
  opt.oblique = true;
  const phantom::HeartModel model(opt);
  const std::vector<Vec3> targets = phantom_lv_points(model, 200);
  const Vec3 heart = model.to_patient(model.shape(0).lv_blood.centre);

  std::printf("registration_tre: 2-D target registration error of a simulated XMR procedure\n");
  std::printf("  targets: %zu points on the phantom's LV blood-pool surface (%d phases, oblique)\n",
              targets.size(), model.phase_count());
  std::printf(
      "  chain: phantom MRI geometry -> patient (HFS) -> MR table -> X-ray table -> C-arm"
      " -> pixels;\n         SID 1200 mm, SOD 800 mm, 0.2 mm pixels (0.133 mm/px at the"
      " isocentre)\n");
  std::printf(
      "  tracking: table plate 6 markers (400 x 150 mm), C-arm tool 6 markers (300 x 300"
      " mm),\n            each about 1 m from the heart; poses = rigid fits to the noisy"
      " markers\n");
  std::printf("  goal: 2 mm at the heart (the paper's system: about 2 mm)\n\n");

  const auto t_start = Clock::now();
  // A tracker's "0.25 mm RMS" accuracy is a 3-D RMS: sigma per axis = 0.25 / sqrt(3).
  run_model(model, heart, targets, rms3d / std::sqrt(3.0), trials,
            "model A (tracker spec read as 3-D RMS per marker)");
  // The pessimistic reading: 0.25 mm per axis.
  run_model(model, heart, targets, rms3d, trials, "model B (the same figure per axis)");
  const double secs = std::chrono::duration<double>(Clock::now() - t_start).count();
  std::printf("  simulation time %.1f s (shared 2-core machine, other builds running)\n\n", secs);

  // Peer: OpenCV cv::projectPoints on the same targets, same pose and intrinsics.
  const SimulatedSuite s = make_simulated_suite(model.geometry(), heart, 30, 15);
  const PeerResult pr = compare_with_opencv(s, targets);
  std::printf("peer: OpenCV cv::projectPoints, %zu targets, LAO 30 / CRA 15\n", targets.size());
  std::printf("  largest disagreement with cathflow's Projection: %.3g px\n", pr.max_diff_px);
  std::printf(
      "  time per point: cathflow %.1f ns, OpenCV %.1f ns (cathflow / OpenCV = %.2f; "
      "shared machine)\n",
      pr.ours_ns_per_point, pr.opencv_ns_per_point, pr.ours_ns_per_point / pr.opencv_ns_per_point);
  return pr.max_diff_px < 1e-6 ? 0 : 1;
}
