// examples/shirt.cpp — Fig. 2d and Fig. 14 (right) of Ho & Komura 2009: a character putting on
// a shirt. Six rings inside and at the fringe of a shirt that moves (the armholes and cuffs of
// the sleeves, the hem and the collar); both arms and the head pass through their rings, one
// LoopSequence (eq. (10), topocoords/loops.hpp) per limb, the three running together in one
// step. The scene (body, paths, the shirt's scripted motion, the step and its guards) is
// examples/common/shirt_scene.hpp, shared with bench/bench_step.cpp (BM_Step_shirt).
//
//   shirt                     the table and the RESULT line
//   shirt --svg PATH          also a picture: snapshots of the shirt coming on
//   shirt --frames PATH       also the motion as CSV "frame,chain,point,x,y,z" and its sidecar
//   shirt --quiet             only the RESULT line
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion (every point, ring points included, moving linearly
// between frames) cannot be certified to keep two capsules apart, over the 18 limb-ring pairs
// and the 3 limb-limb pairs; min_distance = the certified minimum clearance (surface to
// surface) over the same pairs; synthesis_ms = the whole motion (every step), median of 5 runs.
// A run stops when the six rings are passed (plus 20 frames of the shirt settling) or after
// kMaxFrames (1200) frames: then the stalled rings and their writhes are printed.
//
// Last line: RESULT shirt rings=6 passed=.. contacts=.. min_distance=.. synthesis_ms=..
//            frames=.. min_writhe_at_switch=..
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/shirt_scene.hpp"
#include "common/sidecar.hpp"
#include "topocoords/distance.hpp"

namespace {

namespace ex = topocoords_examples;
namespace sh = topocoords_examples::shirt;

/// One run of the scene: the recorded motion and what the sequences did.
struct Run {
  ex::Motion motion;
  std::unique_ptr<sh::Scene> scene;
  std::vector<long> table_frames;  // frames of the table's rows
  std::vector<std::vector<double>> table_writhe;
  std::vector<double> table_min_distance;
  std::vector<std::string> table_note;
};

const char* kRingName[sh::kRings] = {"left armhole", "left cuff", "right armhole", "right cuff", "hem", "collar"};

Run run_scene(bool table) {
  Run run;
  run.scene = std::make_unique<sh::Scene>();
  sh::Scene& s = *run.scene;
  long settle = -1;
  while (s.frame < sh::kMaxFrames) {
    const auto P = s.current_points();
    run.motion.add_frame(P);
    const long f = s.frame;
    const int switched = s.advance();
    if (table && (f % 50 == 0 || switched > 0)) {
      std::vector<double> w;
      for (const auto& sq : s.seq)
        for (std::size_t k = 0; k < 2; ++k) w.push_back(sq.writhe(k));
      double dmin = std::numeric_limits<double>::infinity();
      for (std::size_t l = 0; l < sh::kLimbs; ++l)
        for (std::size_t k = 0; k < sh::kRings; ++k)
          dmin = std::min(dmin, topocoords::chain_distance(P[l], P[sh::kLimbs + k]) - sh::radii()[l]);
      std::string note;
      for (std::size_t l = 0; l < sh::kLimbs; ++l) {
        const auto& sq = s.seq[l];
        if (sq.passed() > 0 && sq.switch_frame().back() == f)
          note += std::string(note.empty() ? "" : ", ") + kRingName[2 * l + sq.passed() - 1] + " passed";
      }
      run.table_frames.push_back(f);
      run.table_writhe.push_back(w);
      run.table_min_distance.push_back(dmin);
      run.table_note.push_back(note);
    }
    if (s.done() && settle < 0) settle = s.frame + 20;
    if (settle >= 0 && s.frame >= settle) break;
  }
  run.motion.add_frame(s.current_points());
  return run;
}

std::vector<std::pair<std::size_t, std::size_t>> measured_pairs() {
  std::vector<std::pair<std::size_t, std::size_t>> p;
  for (std::size_t l = 0; l < sh::kLimbs; ++l)
    for (std::size_t k = 0; k < sh::kRings; ++k) p.emplace_back(l, sh::kLimbs + k);
  p.emplace_back(0, 1);
  p.emplace_back(0, 2);
  p.emplace_back(1, 2);
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;

  // ---- the motion, timed: median of 5 runs (the first one records the table) ----
  std::vector<double> ms;
  Run run;
  for (int r = 0; r < 5; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    Run one = run_scene(r == 0 && !opt.quiet);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (r == 0) run = std::move(one);
  }
  std::sort(ms.begin(), ms.end());
  const double synthesis_ms = ms[2];
  const sh::Scene& s = *run.scene;
  const ex::Motion& m = run.motion;

  // ---- measurements ----
  const auto pairs = measured_pairs();
  const std::vector<double> radii = sh::radii();
  const int contacts = m.count_contacts(pairs, radii);
  const double min_distance = m.min_swept_clearance(pairs, radii);
  const std::size_t passed = s.passed();
  double min_switch = passed > 0 ? std::numeric_limits<double>::infinity() : 0.0;
  for (const auto& sq : s.seq)
    for (double w : sq.switch_writhe()) min_switch = std::min(min_switch, w);

  if (!opt.quiet) {
    std::printf("shirt: Fig. 2d / 14 right of Ho & Komura 2009 (the humanoid, 42 DOF; limbs: left arm, right arm, "
                "head path; six rings of a moving shirt)\n\n");
    std::printf("%6s %8s %8s %8s %8s %8s %8s %9s  %s\n", "frame", "L hole", "L cuff", "R hole", "R cuff", "hem",
                "collar", "min_gap", "");
    for (std::size_t i = 0; i < run.table_frames.size(); ++i) {
      std::printf("%6ld", run.table_frames[i]);
      for (double w : run.table_writhe[i]) std::printf(" %+8.4f", w);
      std::printf(" %9.4f  %s\n", run.table_min_distance[i], run.table_note[i].c_str());
    }
    std::printf("\n%-14s %-10s %8s %10s\n", "ring", "limb", "frame", "writhe");
    for (std::size_t l = 0; l < sh::kLimbs; ++l) {
      const auto& sq = s.seq[l];
      for (std::size_t k = 0; k < 2; ++k) {
        if (k < sq.passed())
          std::printf("%-14s %-10s %8ld %10.4f\n", kRingName[2 * l + k], sh::chain_names()[l].c_str(),
                      sq.switch_frame()[k], sq.switch_writhe()[k]);
        else
          std::printf("%-14s %-10s %8s %10.4f  (stalled: not passed)\n", kRingName[2 * l + k],
                      sh::chain_names()[l].c_str(), "-", sq.writhe(k));
      }
    }
    std::printf("\n%zu frames; %d steps not Solved, %d shortened by the certification, %d backtracks\n",
                m.frames(), s.not_solved, s.shortened, s.backtracks);
    std::printf("swept contacts %d (18 limb-ring pairs, 3 limb-limb pairs); min clearance (swept, certified) "
                "%.4f m; synthesis %.1f ms (median of 5)\n", contacts, min_distance, synthesis_ms);
  }
  if (!opt.frames_path.empty()) {
    std::vector<std::pair<std::size_t, std::size_t>> tracked;
    for (std::size_t k = 0; k < sh::kRings; ++k) tracked.emplace_back(sh::limb_of_ring(k), sh::kLimbs + k);
    ex::SidecarInfo info = ex::sidecar_for(m, "shirt: putting on a shirt (six moving rings)", sh::chain_names(),
                                           tracked, {false, false, false, true, true, true, true, true, true});
    info.radii = radii;
    if (!ex::write_motion(opt.frames_path, m, info)) return 1;
    if (!opt.quiet) std::printf("wrote %s (and its .json)\n", opt.frames_path.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "shirt: a character putting on a shirt (Ho & Komura 2009, Fig. 2d / 14 right)";
    char sub[200];
    std::snprintf(sub, sizeof sub, "six moving rings; both arms and the head pass through theirs (LoopSequence, "
                  "eq. (10)); %zu of 6 passed, %d contacts", passed, contacts);
    so.subtitle = sub;
    const std::size_t last = m.frames() - 1;
    so.row_frames = {{0, 120, 240, 360, 480, 600, last}};
    so.row_titles = {"topology-space control: the sleeves pulled up the arms, the shirt's body over the head"};
    so.chain_names = sh::chain_names();
    so.view = ex::view_from(20, -35);
    if (!ex::svg_motions({&m}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = passed == 6 && contacts == 0;
  std::printf("RESULT shirt rings=6 passed=%zu contacts=%d min_distance=%.4f synthesis_ms=%.1f frames=%zu "
              "min_writhe_at_switch=%.4f\n",
              passed, contacts, min_distance, synthesis_ms, m.frames(), min_switch);
  return ok ? 0 : 1;
}
