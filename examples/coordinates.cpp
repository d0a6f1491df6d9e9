// examples/coordinates.cpp — the topology coordinates of three twists (Fig. 4 and 6 of Ho &
// Komura 2009) and their desired writhe matrices (eq. 4).
//
//   coordinates                    prints the table and a text picture of each writhe matrix
//   coordinates --svg DIR/         also writes DIR/coordinates_<twist>.svg heat maps
//   coordinates --svg PREFIX       ... or PREFIX<twist>.svg
//   coordinates --frames PATH      also the three twisted pairs as one-frame CSVs
//                                  "frame,chain,point,x,y,z" (PATH with _helix, _swapped,
//                                  _strands before the extension) and their sidecars
//   coordinates --quiet            only the RESULT line (and what --svg / --frames wrote: none)
//   coordinates --reachable [--svg DIR/]   the reachable region of desired_writhe_matrix for
//                                  n = 6, 10, 16 (markdown table; with --svg also a figure)
//
// The three twists: a right-handed helix of 3 turns around the middle of a straight chain
// (chain 1 twists around one place of chain 2: writhe ~ +3, density ~ -pi/4), the same with the
// roles swapped (density ~ +pi/4), and two strands twisted around each other (density ~ 0).
// The last line is "RESULT coordinates key=value ...".
// gcc 12 with -march=native (AVX-512) reports a false -Wmaybe-uninitialized inside Eigen's
// packet reductions (_mm512_undefined_pd), used here by maxCoeff() / sum().
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "common/svg.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/writhe.hpp"

namespace {

const double kPi = 3.14159265358979323846;

/// --quiet: say() prints nothing (the RESULT line is printed with std::printf).
bool quiet_output = false;
#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
void say(const char* format, ...) {
  if (quiet_output) return;
  va_list args;
  va_start(args, format);
  std::vfprintf(stdout, format, args);
  va_end(args);
}

// ---- chain builders -------------------------------------------------------------------------

/// A right-handed helix of `turns` turns around the z axis: radius r, height h centred at
/// z = 0, `per_turn` segments per turn, starting at angle `phase`. 3 x (turns*per_turn + 1).
Eigen::Matrix3Xd helix(double turns, int per_turn, double r, double h, double phase = 0) {
  const int n = static_cast<int>(turns * per_turn);
  Eigen::Matrix3Xd P(3, n + 1);
  for (int k = 0; k <= n; ++k) {
    const double s = static_cast<double>(k) / n;
    const double t = 2 * kPi * turns * s + phase;
    P.col(k) << r * std::cos(t), r * std::sin(t), h * (s - 0.5);
  }
  return P;
}

/// The z axis from -L/2 to L/2 in n segments: 3 x (n + 1).
Eigen::Matrix3Xd straight(double L, int n) {
  Eigen::Matrix3Xd P(3, n + 1);
  for (int k = 0; k <= n; ++k) P.col(k) << 0, 0, L * (static_cast<double>(k) / n - 0.5);
  return P;
}

// ---- text output ----------------------------------------------------------------------------

/// A small text picture of T: blocks of rows / columns summed in |T|, one character per block
/// on the ramp " .:-=+*#%@" (darker = more of the writhe there).
void print_picture(const Eigen::MatrixXd& T, int max_rows, int max_cols) {
  const char* ramp = " .:-=+*#%@";
  const Eigen::Index n1 = T.rows(), n2 = T.cols();
  const Eigen::Index br = (n1 + max_rows - 1) / max_rows, bc = (n2 + max_cols - 1) / max_cols;
  const Eigen::Index r = (n1 + br - 1) / br, c = (n2 + bc - 1) / bc;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(r, c);
  for (Eigen::Index j = 0; j < n2; ++j)
    for (Eigen::Index i = 0; i < n1; ++i) B(i / br, j / bc) += std::abs(T(i, j));
  const double m = B.maxCoeff();
  say("      +%s+  chain 2 segments ->\n",
              std::string(static_cast<size_t>(c), '-').c_str());
  for (Eigen::Index i = 0; i < r; ++i) {
    std::string line;
    for (Eigen::Index j = 0; j < c; ++j) {
      const int k = m > 0 ? static_cast<int>(std::lround(9 * B(i, j) / m)) : 0;
      line += ramp[k];
    }
    say("      |%s|%s\n", line.c_str(), i == 0 ? "  chain 1 segments (down)" : "");
  }
  say("      +%s+  (%ld x %ld, blocks of %ld x %ld)\n",
              std::string(static_cast<size_t>(c), '-').c_str(), static_cast<long>(n1),
              static_cast<long>(n2), static_cast<long>(br), static_cast<long>(bc));
}

std::string svg_path(const std::string& target, const std::string& name) {
  if (!target.empty() && target.back() == '/') return target + "coordinates_" + name + ".svg";
  return target + name + ".svg";
}

// ---- the reachable region -------------------------------------------------------------------

struct Reach {
  bool reached;
  double density_error, center_error;
};

Reach try_target(Eigen::Index n1, Eigen::Index n2, double d, const Eigen::Vector2d& c) {
  const topocoords::TopologyCoordinates<double> G{1.0, d, c};
  const Eigen::MatrixXd T = topocoords::desired_writhe_matrix(n1, n2, G);
  const auto tc = topocoords::topology_coordinates(T);
  const double ed = std::abs(topocoords::density_difference(tc.density, d));
  const double ec = (tc.center - c).cwiseAbs().maxCoeff();
  return {ed <= 0.01 && ec <= 0.05, ed, ec};
}

int run_reachable(const std::string& svg_target) {
  // Targets: 64 densities across (-pi/2, pi/2]; centres c = rho (n_k - 1) dir_k for the 8
  // directions dir of the centre box's corners and edge midpoints; rho = 0 .. 0.5.
  const int nd = 64;
  const std::vector<Eigen::Vector2d> dirs = {{1, 0}, {-1, 0}, {0, 1},  {0, -1},
                                             {1, 1}, {1, -1}, {-1, 1}, {-1, -1}};
  const std::vector<double> rhos = {0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5};
  const std::vector<std::pair<Eigen::Index, Eigen::Index>> sizes = {
      {6, 6}, {10, 10}, {16, 16}, {6, 16}};
  say(
      "Reachable region of desired_writhe_matrix (density within 0.01 rad, centre within "
      "0.05 segments).\n");
  say(
      "Targets: %d densities in (-pi/2, pi/2] x 8 centre directions c = rho (n_k - 1) "
      "dir_k, dir in {axes, diagonals}.\n\n",
      nd);
  say("| n1 x n2 |");
  for (double rho : rhos) say(" rho=%.2f |", rho);
  say("\n|---|");
  for (size_t k = 0; k < rhos.size(); ++k) say("---|");
  say("\n");
  // For the figure: per size, per rho, per density: fraction of directions reached.
  std::vector<Eigen::MatrixXd> frac(
      sizes.size(), Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rhos.size()), nd));
  std::vector<std::vector<std::string>> worst(sizes.size());
  for (size_t s = 0; s < sizes.size(); ++s) {
    const auto [n1, n2] = sizes[s];
    say("| %ld x %ld |", static_cast<long>(n1), static_cast<long>(n2));
    for (size_t r = 0; r < rhos.size(); ++r) {
      int ok = 0, total = 0;
      for (int kd = 0; kd < nd; ++kd) {
        const double d = -kPi / 2 + kPi * (kd + 1) / nd;
        for (const Eigen::Vector2d& dir : dirs) {
          const Eigen::Vector2d c(rhos[r] * static_cast<double>(n1 - 1) * dir(0),
                                  rhos[r] * static_cast<double>(n2 - 1) * dir(1));
          const Reach re = try_target(n1, n2, d, c);
          ++total;
          if (re.reached) {
            ++ok;
            frac[s](static_cast<Eigen::Index>(r), kd) += 1.0 / static_cast<double>(dirs.size());
          }
        }
      }
      say(" %5.1f%% |", 100.0 * ok / total);
    }
    say("\n");
  }
  say(
      "\nCell: share of the %d targets at that rho (all densities, all 8 directions) "
      "that reach both tolerances.\n",
      nd * static_cast<int>(dirs.size()));
  // The reach for the named densities along the named directions: the largest rho on a 0.025
  // grid such that every rho' <= rho is reached.
  const std::vector<std::pair<const char*, double>> named = {{"-pi/4 (column, I)", -kPi / 4},
                                                             {"0 (diagonal)", 0.0},
                                                             {"+pi/4 (row)", kPi / 4},
                                                             {"pi/2 (anti-diagonal)", kPi / 2}};
  const std::vector<std::pair<const char*, Eigen::Vector2d>> named_dirs = {
      {"c1 only", {1, 0}}, {"c2 only", {0, 1}}, {"(+,+)", {1, 1}}, {"(+,-)", {1, -1}}};
  say(
      "\nLargest rho = |c_k| / (n_k - 1) reached from 0 up (step 0.025), by density and "
      "centre direction:\n\n");
  say("| n1 x n2 | density |");
  for (const auto& nd_ : named_dirs) say(" %s |", nd_.first);
  say("\n|---|---|---|---|---|---|\n");
  for (const auto& sz : sizes) {
    for (const auto& nm : named) {
      say("| %ld x %ld | %s |", static_cast<long>(sz.first), static_cast<long>(sz.second),
                  nm.first);
      for (const auto& nd_ : named_dirs) {
        double reach = 0;
        for (int k = 1; k <= 20; ++k) {
          const double rho = 0.025 * k;
          const Eigen::Vector2d c(rho * static_cast<double>(sz.first - 1) * nd_.second(0),
                                  rho * static_cast<double>(sz.second - 1) * nd_.second(1));
          if (!try_target(sz.first, sz.second, nm.second, c).reached) break;
          reach = rho;
        }
        say(" %.3f |", reach);
      }
      say("\n");
    }
  }
  if (!svg_target.empty()) {
    // Figure: one panel per size, x = density, y = rho, colour = share of directions reached.
    const double cw = 5, ch = 14, left = 60, top = 40, gap = 40;
    const double panel_w = nd * cw, panel_h = static_cast<double>(rhos.size()) * ch;
    topocoords_examples::svg::Document doc(
        left + static_cast<double>(sizes.size()) * (panel_w + gap) + 20, top + panel_h + 70);
    doc.text(left, 20,
             "desired_writhe_matrix: share of centre directions reaching d within 0.01 rad and c "
             "within 0.05 segments",
             13, "start", "font-weight=\"bold\"");
    for (size_t s = 0; s < sizes.size(); ++s) {
      const double x0 = left + static_cast<double>(s) * (panel_w + gap);
      // The panel in the "all reached" colour, then only the cells that are not.
      doc.rect(x0, top, panel_w, panel_h, topocoords_examples::svg::sequential(1.0));
      for (size_t r = 0; r < rhos.size(); ++r)
        for (int kd = 0; kd < nd; ++kd) {
          const double f = frac[s](static_cast<Eigen::Index>(r), kd);
          if (f < 1.0)
            doc.rect(x0 + kd * cw, top + panel_h - static_cast<double>(r + 1) * ch, cw, ch,
                     topocoords_examples::svg::sequential(f));
        }
      doc.rect(x0, top, panel_w, panel_h, "none", "stroke=\"#444\"");
      char buf[64];
      std::snprintf(buf, sizeof buf, "%ld x %ld", static_cast<long>(sizes[s].first),
                    static_cast<long>(sizes[s].second));
      doc.text(x0 + panel_w / 2, top + panel_h + 16, buf, 12, "middle");
      doc.text(x0, top + panel_h + 30, "-pi/2", 9, "start");
      doc.text(x0 + panel_w / 2, top + panel_h + 30, "density 0", 9, "middle");
      doc.text(x0 + panel_w, top + panel_h + 30, "pi/2", 9, "end");
      for (size_t r = 0; r < rhos.size(); r += 2) {
        std::snprintf(buf, sizeof buf, "%.2f", rhos[r]);
        doc.text(x0 - 4, top + panel_h - (static_cast<double>(r) + 0.5) * ch + 3, buf, 9, "end");
      }
    }
    doc.text(left - 40, top + panel_h / 2, "rho = |c_k| / (n_k - 1)", 10, "middle",
             "transform=\"rotate(-90 " + topocoords_examples::svg::Document::num(left - 40) + " " +
                 topocoords_examples::svg::Document::num(top + panel_h / 2) + ")\"");
    doc.text(left, top + panel_h + 52,
             "dark green: all 8 directions reached; grey: none. Rows: rho = 0, 0.05, ..., 0.5.",
             10);
    const std::string path = svg_path(svg_target, "reachable");
    if (!doc.write(path)) {
      std::fprintf(stderr, "cannot write %s\n", path.c_str());
      return 1;
    }
    say("wrote %s\n", path.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string svg_target, frames_path;
  bool reachable = false;
  for (int k = 1; k < argc; ++k) {
    if (std::strcmp(argv[k], "--svg") == 0 && k + 1 < argc) {
      svg_target = argv[++k];
    } else if (std::strcmp(argv[k], "--frames") == 0 && k + 1 < argc) {
      frames_path = argv[++k];
    } else if (std::strcmp(argv[k], "--quiet") == 0) {
      quiet_output = true;
    } else if (std::strcmp(argv[k], "--reachable") == 0) {
      reachable = true;
    } else {
      std::fprintf(stderr,
                   "usage: %s [--svg DIR/|PREFIX] [--frames PATH] [--quiet] [--reachable]\n",
                   argv[0]);
      return std::strcmp(argv[k], "--help") == 0 ? 0 : 2;
    }
  }
  if (reachable) return run_reachable(svg_target);

  const auto start = std::chrono::steady_clock::now();
  // A tight right-handed helix (3 turns, radius 1, height 1.5, 48 segments) around the middle
  // of a straight chain of length 40 (40 segments); two strands of radius 1, height 12, half a
  // turn apart, 3 turns each.
  const Eigen::Matrix3Xd H = helix(3, 16, 1.0, 1.5);
  const Eigen::Matrix3Xd L = straight(40, 40);
  const Eigen::Matrix3Xd A = helix(3, 16, 1.0, 12.0, 0.0);
  const Eigen::Matrix3Xd B = helix(3, 16, 1.0, 12.0, kPi);
  struct Twist {
    const char* key;
    const char* what;
    Eigen::MatrixXd T;
    topocoords::TopologyCoordinates<double> tc;
    Eigen::Matrix3Xd chain1, chain2;
  };
  std::vector<Twist> twists = {
      {"helix", "helix (chain 1) around a line (chain 2)", topocoords::writhe_matrix(H, L), {}, H, L},
      {"swapped", "line (chain 1) inside a helix (chain 2)", topocoords::writhe_matrix(L, H), {}, L, H},
      {"strands", "two strands twisted around each other", topocoords::writhe_matrix(A, B), {}, A, B},
  };
  for (Twist& t : twists) t.tc = topocoords::topology_coordinates(t.T);

  say(
      "Topology coordinates (Ho & Komura 2009): writhe w (eq. 2), density d (section "
      "2.2; -pi/4 = chain 1\naround one place of chain 2, 0 = mutual twist, +pi/4 = "
      "chain 2 around chain 1), centre c\n(eq. 3, segments from the matrix centre).\n\n");
  say("%-42s %8s %9s %8s %8s %9s\n", "twist", "size", "writhe", "density", "d/(pi/4)",
              "centre");
  for (const Twist& t : twists) {
    char size[32];
    std::snprintf(size, sizeof size, "%ldx%ld", static_cast<long>(t.T.rows()),
                  static_cast<long>(t.T.cols()));
    say("%-42s %8s %+9.4f %+8.4f %+8.3f (%+.2f, %+.2f)\n", t.what, size, t.tc.writhe,
                t.tc.density, t.tc.density / (kPi / 4), t.tc.center(0), t.tc.center(1));
  }
  for (const Twist& t : twists) {
    say("\n  %s: |T| by blocks\n", t.what);
    print_picture(t.T, 12, 24);
  }

  // The desired writhe matrix of each twist's (w, d), moved to the centre (1.5, -1), on a
  // 12 x 10 grid (eq. 4), and its coordinates measured back.
  const Eigen::Vector2d moved(1.5, -1.0);
  say(
      "\nDesired writhe matrices T_d = S(Tr(R(I, d + pi/4), c), w) on a 12 x 10 grid, "
      "for each twist's (w, d) at c = (%+.1f, %+.1f):\n",
      moved(0), moved(1));
  say("%-10s %28s %28s %10s %10s\n", "twist", "target (w, d, c)", "T_d gives (w, d, c)",
              "|dd| rad", "|dc| seg");
  double worst_d = 0, worst_c = 0;
  std::vector<Eigen::MatrixXd> desired;
  for (const Twist& t : twists) {
    const topocoords::TopologyCoordinates<double> G{t.tc.writhe, t.tc.density, moved};
    const Eigen::MatrixXd Td = topocoords::desired_writhe_matrix(12, 10, G);
    const auto g = topocoords::topology_coordinates(Td);
    const double ed = std::abs(topocoords::density_difference(g.density, G.density));
    const double ec = (g.center - G.center).cwiseAbs().maxCoeff();
    worst_d = std::max(worst_d, ed);
    worst_c = std::max(worst_c, ec);
    say("%-10s (%+.3f, %+.3f, %+.2f, %+.2f) (%+.3f, %+.3f, %+.2f, %+.2f) %10.2e %10.2e\n",
                t.key, G.writhe, G.density, G.center(0), G.center(1), g.writhe, g.density,
                g.center(0), g.center(1), ed, ec);
    desired.push_back(Td);
  }
  say("\n  T_d of the strands' coordinates: |T_d| by entries\n");
  print_picture(desired[2], 12, 24);

  if (!svg_target.empty()) {
    for (size_t k = 0; k < twists.size(); ++k) {
      const Twist& t = twists[k];
      char sub[160];
      std::snprintf(sub, sizeof sub,
                    "w = %+.3f, d = %+.3f rad, c = (%+.2f, %+.2f); dashed: "
                    "density axis",
                    t.tc.writhe, t.tc.density, t.tc.center(0), t.tc.center(1));
      const auto doc =
          topocoords_examples::svg::heat_map(t.T, t.what, sub, &t.tc.center, t.tc.density);
      const std::string path = svg_path(svg_target, t.key);
      if (!doc.write(path)) {
        std::fprintf(stderr, "cannot write %s\n", path.c_str());
        return 1;
      }
      say("wrote %s\n", path.c_str());
      const auto g = topocoords::topology_coordinates(desired[k]);
      std::snprintf(sub, sizeof sub, "T_d: w = %+.3f, d = %+.3f rad, c = (%+.2f, %+.2f)", g.writhe,
                    g.density, g.center(0), g.center(1));
      const auto dd = topocoords_examples::svg::heat_map(
          desired[k], std::string("desired writhe matrix for the ") + t.key, sub, &g.center,
          g.density);
      const std::string dpath = svg_path(svg_target, std::string("desired_") + t.key);
      if (!dd.write(dpath)) {
        std::fprintf(stderr, "cannot write %s\n", dpath.c_str());
        return 1;
      }
      say("wrote %s\n", dpath.c_str());
    }
  }
  if (!frames_path.empty()) {
    for (const Twist& t : twists) {
      topocoords_examples::Motion m;
      m.add_frame({t.chain1, t.chain2});
      const std::string path =
          topocoords_examples::frames_path_with_suffix(frames_path, std::string("_") + t.key);
      if (!topocoords_examples::write_motion(
              path, m, topocoords_examples::sidecar_for(m, t.what, {"chain 1", "chain 2"}, {{0, 1}})))
        return 1;
      say("wrote %s\n", path.c_str());
    }
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  say("\n(%.1f ms)\n", ms);
  std::printf(
      "RESULT coordinates helix_writhe=%.4f helix_density=%.4f swapped_writhe=%.4f "
      "swapped_density=%.4f strands_writhe=%.4f strands_density=%.4f "
      "desired_max_density_error=%.2e desired_max_center_error=%.2e\n",
      twists[0].tc.writhe, twists[0].tc.density, twists[1].tc.writhe, twists[1].tc.density,
      twists[2].tc.writhe, twists[2].tc.density, worst_d, worst_c);
  return 0;
}
