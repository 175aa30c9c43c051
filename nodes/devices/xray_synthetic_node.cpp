// nodes/devices/xray_synthetic_node.cpp — devices.XraySynthetic: synthetic fluoroscopy of a
// simulated procedure (the phantom's heart at the true cardiac phase, a moving catheter, quantum
// noise) through the registration chain's projection; model in xray_synthetic.hpp.
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/xray_synthetic.hpp"

namespace cathflow::devices {
namespace {

class XraySynthetic final : public Node {
 public:
  static NodeDecl declare() {
    NodeDecl d(
        "devices.XraySynthetic",
        "Synthetic fluoroscopy frames of a simulated procedure, one per message on `clock` (at "
        "its timestamp; devices.FrameClock gives a frame rate). Each frame is the X-ray "
        "attenuation of the phantom's anatomy (core/phantom HeartModel: chest, LV and RV blood "
        "pools, myocardium; line integrals in closed form) at the true cardiac phase, seen "
        "through `projection` (the registration chain's 3x4 projection from `anatomy_frame` to "
        "detector pixels, the frame's size is the detector's), plus a catheter wire whose tip "
        "sweeps a known 3-D path inside the LV, and quantum noise: N ~ Poisson(N0 exp(-A)) "
        "photons, shown as the measured line integral ln(N0/N) windowed to the pixel range "
        "(more attenuation is brighter). The true phase comes from a replica of "
        "devices.EcgSynthetic's model run with the `ecg_*` params: give them the values (and "
        "seed) of the run's EcgSynthetic and the images beat with that ECG. The true phase, "
        "catheter tip (3-D and projected) and timing come out on `true_phase`, `tip` and "
        "`truth`, with the frame's timestamp and sequence number. The anatomy's noise-free "
        "line integrals are computed once per phase and projection and kept (one float per "
        "detector pixel and phase, at most 512 MB); a 1024 x 1024 frame then takes ~20 ms of "
        "CPU (noise, catheter), spread over the run's threads. The phantom params (`phases`, "
        "`oblique`, `series_heart_rate_bpm`) must match the io.Phantom of the mesh series.");
    std::move(d)
        .input("clock", "Any",
               "one frame per message, at the message's timestamp (e.g. "
               "devices.FrameClock.tick); the frame number is its sequence")
        .latest_input("projection", "Projection",
                      "3x4 projection from `anatomy_frame` to detector pixels (newest held; e.g. "
                      "registration.Compose of the chain ending in registration.CArmProjection)")
        .output("frame", "XrayFrame", "the synthetic frame (8 or 16 bits)")
        .output("true_phase", "CardiacPhase",
                "the true cardiac phase of the frame (index into the phantom's series)")
        .output("tip", "Pose",
                "the true catheter tip: a translation from 'catheter_tip' to `anatomy_frame`")
        .output("truth", "String",
                "one JSON object per frame: frame, time_s, phase, cycle_fraction, "
                "time_since_r_ms, rr_s, tip_mm [x,y,z], tip_px [u,v], tip_depth, tip_in_image")
        .param(ParamDecl::string("anatomy_frame", "patient",
                                 "the frame the phantom's anatomy (patient LPS mm of its MRI) is "
                                 "placed in; the projection must start from it"))
        .param(ParamDecl::integer("phases", 20, "phantom: number of cardiac phases").range(1, 200))
        .param(ParamDecl::boolean("oblique", false,
                                  "phantom: the heart's long axis tilted as a real heart's "
                                  "(io.Phantom's `oblique`)"))
        .param(ParamDecl::real("series_heart_rate_bpm", 70,
                               "phantom: heart rate of the MRI acquisition (its nominal RR; "
                               "io.Phantom's `heart_rate_bpm`)")
                   .range(20, 250)
                   .with_unit("bpm"))
        .param(ParamDecl::real("mu_body_per_mm", 0.02, "attenuation of soft tissue")
                   .range(0, 1)
                   .with_unit("1/mm"))
        .param(ParamDecl::real("blood_contrast_per_mm", 0.003,
                               "extra attenuation of the blood pools (dilute contrast)")
                   .range(-0.1, 1)
                   .with_unit("1/mm"))
        .param(ParamDecl::real("myocardium_contrast_per_mm", 0.001,
                               "extra attenuation of the myocardium")
                   .range(-0.1, 1)
                   .with_unit("1/mm"))
        .param(ParamDecl::real("photons_per_pixel", 20000,
                               "dose: photons per pixel reaching the detector without patient")
                   .range(1, 1e9)
                   .with_unit("photons"))
        .param(ParamDecl::boolean("noise", true, "quantum (Poisson) noise"))
        .param(
            ParamDecl::integer("noise_seed", 1, "seed of the quantum noise").range(0, 2147483647))
        .param(ParamDecl::real("window_min", 2.0, "line integral shown as 0").range(-100, 100))
        .param(ParamDecl::real("window_max", 7.0, "line integral shown as the maximum value")
                   .range(-100, 100))
        .param(ParamDecl::choice("bits", "16", {"16", "8"}, "pixel depth of the frames"))
        .param(ParamDecl::boolean("catheter", true, "draw the catheter"))
        .param(ParamDecl::real("catheter_radius_mm", 0.6, "radius of the wire")
                   .range(0.05, 10)
                   .with_unit("mm"))
        .param(ParamDecl::real("catheter_mu_per_mm", 0.4, "attenuation of the wire")
                   .range(0, 100)
                   .with_unit("1/mm"))
        .param(ParamDecl::real("tip_radius_mm", 1.2, "radius of the tip electrode (0 = none)")
                   .range(0, 20)
                   .with_unit("mm"))
        .param(ParamDecl::real("tip_mu_per_mm", 1.5, "attenuation of the tip electrode")
                   .range(0, 100)
                   .with_unit("1/mm"))
        .param(ParamDecl::real("catheter_period_s", 6, "time for one sweep of the tip's path")
                   .range(0.1, 1e6)
                   .with_unit("s"));
    // The ECG model's settings: the same names and defaults as devices.EcgSynthetic, prefixed.
    std::move(d)
        .param(ParamDecl::real("ecg_sample_rate_hz", 500, "EcgSynthetic's sample_rate_hz")
                   .range(50, 20000)
                   .with_unit("Hz"))
        .param(ParamDecl::real("ecg_heart_rate_bpm", 70, "EcgSynthetic's heart_rate_bpm")
                   .range(20, 250)
                   .with_unit("bpm"))
        .param(ParamDecl::real("ecg_hrv_std_s", 0.02, "EcgSynthetic's hrv_std_s")
                   .range(0, 0.3)
                   .with_unit("s"))
        .param(ParamDecl::real("ecg_lf_hf", 0.5, "EcgSynthetic's lf_hf").range(0, 20))
        .param(ParamDecl::real("ecg_noise_mv", 0.01, "EcgSynthetic's noise_mv")
                   .range(0, 5)
                   .with_unit("mV"))
        .param(ParamDecl::real("ecg_wander_mv", 0.1, "EcgSynthetic's wander_mv")
                   .range(0, 5)
                   .with_unit("mV"))
        .param(ParamDecl::real("ecg_wander_hz", 0.25, "EcgSynthetic's wander_hz")
                   .range(0, 2)
                   .with_unit("Hz"))
        .param(ParamDecl::real("ecg_mains_mv", 0, "EcgSynthetic's mains_mv")
                   .range(0, 5)
                   .with_unit("mV"))
        .param(ParamDecl::real("ecg_mains_hz", 50, "EcgSynthetic's mains_hz")
                   .range(1, 1000)
                   .with_unit("Hz"))
        .param(ParamDecl::real("ecg_ectopic_rate", 0, "EcgSynthetic's ectopic_rate").range(0, 0.5))
        .param(
            ParamDecl::real("ecg_ectopic_prematurity", 0.35, "EcgSynthetic's ectopic_prematurity")
                .range(0.05, 0.5))
        .param(ParamDecl::real("ecg_r_amplitude_mv", 1.2, "EcgSynthetic's r_amplitude_mv")
                   .range(0.01, 10)
                   .with_unit("mV"))
        .param(ParamDecl::integer("ecg_seed", 1, "EcgSynthetic's seed").range(0, 2147483647))
        .param(ParamDecl::real("ecg_start_s", 0, "EcgSynthetic's start_s")
                   .range(0, 1e9)
                   .with_unit("s"));
    return d;
  }

  void configure(const Params& p) override {
    XraySimConfig c;
    c.phantom.phases = static_cast<int>(p.get_int("phases"));
    c.phantom.oblique = p.get_bool("oblique");
    c.phantom.heart_rate_bpm = p.get_float("series_heart_rate_bpm");
    c.mu_body_per_mm = p.get_float("mu_body_per_mm");
    c.blood_contrast_per_mm = p.get_float("blood_contrast_per_mm");
    c.myocardium_contrast_per_mm = p.get_float("myocardium_contrast_per_mm");
    c.photons_per_pixel = p.get_float("photons_per_pixel");
    c.noise = p.get_bool("noise");
    c.noise_seed = static_cast<std::uint64_t>(p.get_int("noise_seed"));
    c.window_min = p.get_float("window_min");
    c.window_max = p.get_float("window_max");
    c.bits = p.get_enum("bits") == "8" ? 8 : 16;
    c.catheter = p.get_bool("catheter");
    c.catheter_radius_mm = p.get_float("catheter_radius_mm");
    c.catheter_mu_per_mm = p.get_float("catheter_mu_per_mm");
    c.tip_radius_mm = p.get_float("tip_radius_mm");
    c.tip_mu_per_mm = p.get_float("tip_mu_per_mm");
    c.catheter_period_s = p.get_float("catheter_period_s");
    if (!(c.window_max > c.window_min))
      throw std::invalid_argument("param 'window_max': expected more than window_min (" +
                                  std::to_string(c.window_min) + "), found " +
                                  std::to_string(c.window_max));
    sim_.emplace(c);
    EcgSynConfig e;
    e.sample_rate_hz = p.get_float("ecg_sample_rate_hz");
    e.heart_rate_bpm = p.get_float("ecg_heart_rate_bpm");
    e.hrv_std_s = p.get_float("ecg_hrv_std_s");
    e.lf_hf = p.get_float("ecg_lf_hf");
    e.noise_mv = p.get_float("ecg_noise_mv");
    e.wander_mv = p.get_float("ecg_wander_mv");
    e.wander_hz = p.get_float("ecg_wander_hz");
    e.mains_mv = p.get_float("ecg_mains_mv");
    e.mains_hz = p.get_float("ecg_mains_hz");
    e.ectopic_rate = p.get_float("ecg_ectopic_rate");
    e.ectopic_prematurity = p.get_float("ecg_ectopic_prematurity");
    e.r_amplitude_mv = p.get_float("ecg_r_amplitude_mv");
    e.seed = static_cast<std::uint64_t>(p.get_int("ecg_seed"));
    const auto& heart = sim_->heart();
    std::vector<double> trig;
    for (int i = 0; i < heart.phase_count(); ++i) trig.push_back(heart.trigger_time_ms(i));
    clock_.emplace(e, p.get_float("ecg_start_s"), std::move(trig), heart.nominal_interval_ms());
    anatomy_frame_ = p.get_string("anatomy_frame");
  }

  void process(Context& ctx) override {
    const auto proj = ctx.in<Projection>("projection");
    if (proj->from != anatomy_frame_)
      throw std::runtime_error("input 'projection' starts from frame '" + proj->from +
                               "', expected '" + anatomy_frame_ +
                               "' (param anatomy_frame): compose the registration chain up to "
                               "the anatomy's frame, or set anatomy_frame");
    const Message& trig = ctx.trigger();
    const double t_s = static_cast<double>(trig.timestamp_ns) * 1e-9;
    const auto st = clock_->at(t_s);
    XrayTruth truth;
    XrayFrame f;
    try {
      f = sim_->render(*proj, st.phase, t_s, trig.seq, &truth);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("input 'projection': ") + e.what());
    }
    f.frame_number = trig.seq;
    f.timestamp_ns = trig.timestamp_ns;
    ctx.emit("frame", std::make_shared<const XrayFrame>(std::move(f)));

    auto ph = std::make_shared<CardiacPhase>();
    ph->phase_index = st.phase;
    ph->phase_count = sim_->heart().phase_count();
    ph->cycle_fraction = st.cycle_fraction;
    ph->time_since_r_ms = st.time_since_r_ms;
    ph->frame_time_ns = trig.timestamp_ns;
    ctx.emit("true_phase", std::shared_ptr<const CardiacPhase>(std::move(ph)));

    auto pose = std::make_shared<Pose>();
    pose->transform.matrix = Mat4::translation(truth.tip);
    pose->transform.from = "catheter_tip";
    pose->transform.to = anatomy_frame_;
    pose->timestamp_ns = trig.timestamp_ns;
    pose->tool = "catheter_tip";
    pose->valid = true;
    ctx.emit("tip", std::shared_ptr<const Pose>(std::move(pose)));

    nlohmann::ordered_json j;
    j["frame"] = trig.seq;
    j["time_s"] = t_s;
    j["phase"] = st.phase;
    j["cycle_fraction"] = st.cycle_fraction;
    j["time_since_r_ms"] = st.time_since_r_ms;
    j["rr_s"] = st.rr_s;
    j["tip_mm"] = {truth.tip.x, truth.tip.y, truth.tip.z};
    j["tip_px"] = {truth.tip_px[0], truth.tip_px[1]};
    j["tip_depth"] = truth.tip_depth;
    j["tip_in_image"] = truth.tip_in_image;
    ctx.emit("truth", std::make_shared<const std::string>(j.dump()));
  }

 private:
  std::optional<XraySimulator> sim_;
  std::optional<TrueCardiacClock> clock_;
  std::string anatomy_frame_ = "patient";
};
CATHFLOW_REGISTER_NODE(XraySynthetic);

}  // namespace
}  // namespace cathflow::devices
