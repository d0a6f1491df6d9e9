// examples/common/motion.hpp — a recorder of chain motions for the examples (never part of the
// library): frames of chains, the CSV frame dump, penetration counts, minimum distances, an SVG
// of snapshots, and the examples' command line (--frames PATH, --svg PATH, --quiet).
//
// API (namespace topocoords_examples; stable, other examples include it):
//
//   Motion m;                               // empty recording
//   m.add_frame({P0, P1, ...});             // one frame: a list of chains, each 3 x N points
//   m.frames(), m.chains(f), m.chain(f, c)  // sizes and access (0-based)
//   m.append(other)                         // other's frames after this one's (same chain count)
//   Motion::merge(a, b)                     // frame-wise: a's chains then b's (shorter one is
//                                           // padded with its last frame)
//   m.write_frames_csv(path)                // "frame,chain,point,x,y,z" with that header,
//                                           // all 0-based; false if it cannot be written
//   m.contact_events(a, b, radius)          // swept contacts: consecutive frames f, f+1 whose
//   m.count_contacts(a, b, radius)          // motion (points moving linearly, as drawn) cannot be
//   m.count_contacts({{a, b}, ...}, radii)  // certified to keep chains a and b farther apart than
//                                           // radius (r_a + r_b; radii: one per chain):
//                                           // topocoords::swept_contact's lower bound <= radius
//   m.contact_runs({{a, b}, ...}, radii)    // those contacts as runs of frames, "40-54, 70-115"
//   m.min_swept_distance(a, b)              // certified minimum distance of a and b over the
//   m.min_swept_clearance(pairs, radii)     // whole motion (lower bound); minus r_a + r_b
//   m.count_penetrations(a, b)              // GLI jumps (consecutive frames f, f+1, one segment
//   m.count_penetrations({{a, b}, ...})     // of chain a, one of chain b) with |GLI(f+1) -
//                                           // GLI(f)| > 0.5; misses a segment passing near a
//                                           // joint (the jump splits over 2-4 pairs): only for
//                                           // comparison, contacts are the measure
//   m.penetration_events(a, b)              // the same events with frame and segment indices
//   m.min_distance(a, b)                    // min over frames of chain_distance(a, b) (at the
//                                           // frames only; min_swept_distance covers between)
//   svg_motions(rows, options)              // svg::Document: one row per Motion, a few
//                                           // projected snapshots per row (see SvgOptions;
//                                           // row_frames picks the frames of a row)
//   parse_options(argc, argv, usage)        // --frames PATH, --svg PATH, --quiet, --help
//   parse_options(argc, argv, usage, {{"--perturbations", &n}})   // and integer options
//   frames_path_with_suffix(path, "_joint")  // out.csv -> out_joint.csv (one file per motion)
//
// Contacts are counted with topocoords::swept_contact (branch and bound over the linear motion
// of the points between two frames, a certified lower bound of the distance): a contact is a
// frame pair whose lower bound is <= the combined radius, so "0 contacts" is a proof that the
// drawn motion never brings the two capsules (or lines, radius 0) together, never a sample.
// Conventions: the GLI is topocoords::segment_gli via topocoords::writhe_matrix (eq. (1), with
// its 1/(4 pi)); a segment pair's GLI lies in [-1/2, 1/2] and jumps by up to 1 in sign when the
// two segments pass through each other, so a jump above 0.5 between two frames is a crossing
// (a large but smooth change of a close pair stays well below it at small steps). Frames whose
// chains a and b differ in size from the previous frame's are not compared.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/svg.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords_examples {

/// One crossing event: between frames `frame` and `frame + 1`, segment `seg_a` of chain a and
/// segment `seg_b` of chain b changed their GLI by `jump` (signed: GLI(f+1) - GLI(f)).
struct PenetrationEvent {
  std::size_t frame;
  Eigen::Index seg_a, seg_b;
  double jump;
};

/// One swept contact: over the motion from frame `frame` to `frame + 1`, chains a and b may come
/// within the radius; `distance` is the certified lower bound of their distance over that motion
/// (<= radius), attained near segment `seg_a` of a and `seg_b` of b at `time` in [0, 1].
struct ContactEvent {
  std::size_t frame;
  Eigen::Index seg_a, seg_b;
  double distance, time;
};

/// A recorded motion: frame f holds a list of chains, chain c a 3 x N matrix of points.
class Motion {
 public:
  using Chain = Eigen::Matrix3Xd;
  using Frame = std::vector<Chain>;

  void add_frame(Frame chains) { frames_.push_back(std::move(chains)); }

  std::size_t frames() const { return frames_.size(); }
  std::size_t chains(std::size_t f) const { return frames_[f].size(); }
  const Chain& chain(std::size_t f, std::size_t c) const { return frames_[f][c]; }
  const Frame& frame(std::size_t f) const { return frames_[f]; }

  /// Appends `other`'s frames after this motion's.
  void append(const Motion& other) {
    frames_.insert(frames_.end(), other.frames_.begin(), other.frames_.end());
  }

  /// Frame-wise union: frame f holds a's chains of frame f, then b's. The shorter motion is
  /// padded with its last frame (an empty motion contributes no chains).
  static Motion merge(const Motion& a, const Motion& b) {
    Motion m;
    const std::size_t n = std::max(a.frames(), b.frames());
    for (std::size_t f = 0; f < n; ++f) {
      Frame fr;
      if (a.frames() > 0) {
        const Frame& fa = a.frames_[std::min(f, a.frames() - 1)];
        fr.insert(fr.end(), fa.begin(), fa.end());
      }
      if (b.frames() > 0) {
        const Frame& fb = b.frames_[std::min(f, b.frames() - 1)];
        fr.insert(fr.end(), fb.begin(), fb.end());
      }
      m.add_frame(std::move(fr));
    }
    return m;
  }

  /// Writes "frame,chain,point,x,y,z" (header line, then one line per point, 0-based indices,
  /// %.9g coordinates). False if the file cannot be written.
  bool write_frames_csv(const std::string& path) const {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (f == nullptr) return false;
    std::fprintf(f, "frame,chain,point,x,y,z\n");
    for (std::size_t fr = 0; fr < frames_.size(); ++fr)
      for (std::size_t c = 0; c < frames_[fr].size(); ++c) {
        const Chain& P = frames_[fr][c];
        for (Eigen::Index k = 0; k < P.cols(); ++k)
          std::fprintf(f, "%zu,%zu,%ld,%.9g,%.9g,%.9g\n", fr, c, static_cast<long>(k), P(0, k),
                       P(1, k), P(2, k));
      }
    const bool ok = std::ferror(f) == 0;
    return std::fclose(f) == 0 && ok;
  }

  /// Every crossing event between chains a and b over all consecutive frame pairs (including
  /// the last): |GLI(f+1) - GLI(f)| > threshold for a segment pair (one per chain).
  std::vector<PenetrationEvent> penetration_events(std::size_t a, std::size_t b,
                                                   double threshold = 0.5) const {
    std::vector<PenetrationEvent> events;
    Eigen::MatrixXd prev, cur;
    bool have_prev = false;
    for (std::size_t f = 0; f < frames_.size(); ++f) {
      if (a >= frames_[f].size() || b >= frames_[f].size()) {
        have_prev = false;
        continue;
      }
      cur = topocoords::writhe_matrix(frames_[f][a], frames_[f][b]);
      if (have_prev && prev.rows() == cur.rows() && prev.cols() == cur.cols()) {
        for (Eigen::Index j = 0; j < cur.cols(); ++j)
          for (Eigen::Index i = 0; i < cur.rows(); ++i) {
            const double jump = cur(i, j) - prev(i, j);
            // NaN (a degenerate frame) counts as a crossing: it cannot be ruled out.
            if (!(std::abs(jump) <= threshold)) events.push_back({f - 1, i, j, jump});
          }
      }
      prev.swap(cur);
      have_prev = true;
    }
    return events;
  }

  int count_penetrations(std::size_t a, std::size_t b, double threshold = 0.5) const {
    return static_cast<int>(penetration_events(a, b, threshold).size());
  }

  int count_penetrations(const std::vector<std::pair<std::size_t, std::size_t>>& pairs,
                         double threshold = 0.5) const {
    int n = 0;
    for (const auto& p : pairs) n += count_penetrations(p.first, p.second, threshold);
    return n;
  }

  /// Every frame pair (f, f + 1) over which chains a and b may come within `radius` (their
  /// combined capsule radius r_a + r_b; 0 for lines): topocoords::swept_contact of the points
  /// moving linearly from frame f to f + 1, contact when its certified lower bound is <= radius.
  /// A one-frame motion is checked at that frame. Frame pairs where either chain is missing or
  /// changes its size are skipped.
  std::vector<ContactEvent> contact_events(std::size_t a, std::size_t b, double radius = 0) const {
    std::vector<ContactEvent> events;
    for_each_sweep(a, b, radius, [&](std::size_t f, const topocoords::SweptContact<double>& r) {
      if (r.contact) events.push_back({f, r.segment_a, r.segment_b, r.lower_bound, r.time});
    });
    return events;
  }
  int count_contacts(std::size_t a, std::size_t b, double radius = 0) const {
    return static_cast<int>(contact_events(a, b, radius).size());
  }
  /// Contacts over several chain pairs; radii: one capsule radius per chain (empty: lines), the
  /// pair (a, b) in contact within radii[a] + radii[b].
  int count_contacts(const std::vector<std::pair<std::size_t, std::size_t>>& pairs,
                     const std::vector<double>& radii = {}) const {
    int n = 0;
    for (const auto& p : pairs) n += count_contacts(p.first, p.second, pair_radius(p, radii));
    return n;
  }

  /// Certified lower bound of the distance of chains a and b over the whole motion (every frame
  /// pair's motion, points moving linearly): the smallest swept_contact lower bound. +inf
  /// without a frame holding both chains.
  double min_swept_distance(std::size_t a, std::size_t b) const {
    double best = std::numeric_limits<double>::infinity();
    for_each_sweep(a, b, 0.0, [&](std::size_t, const topocoords::SweptContact<double>& r) {
      best = std::min(best, static_cast<double>(r.lower_bound));
    });
    return best;
  }
  /// min over the pairs of min_swept_distance(a, b) - (radii[a] + radii[b]): the smallest gap
  /// between the capsules' surfaces over the motion (certified: a lower bound).
  double min_swept_clearance(const std::vector<std::pair<std::size_t, std::size_t>>& pairs,
                             const std::vector<double>& radii = {}) const {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& p : pairs)
      best = std::min(best, min_swept_distance(p.first, p.second) - pair_radius(p, radii));
    return best;
  }
  /// The frame pairs with a swept contact over `pairs` as runs of consecutive frames, "a-b, c-d"
  /// (a run a-b: the motions from frame a to frame b); "none" without contacts.
  std::string contact_runs(const std::vector<std::pair<std::size_t, std::size_t>>& pairs,
                           const std::vector<double>& radii = {}) const {
    std::vector<std::size_t> at;
    for (const auto& p : pairs)
      for (const auto& e : contact_events(p.first, p.second, pair_radius(p, radii))) at.push_back(e.frame);
    std::sort(at.begin(), at.end());
    at.erase(std::unique(at.begin(), at.end()), at.end());
    std::string runs;
    for (std::size_t i = 0; i < at.size(); ++i) {
      if (i == 0 || at[i] != at[i - 1] + 1) runs += (runs.empty() ? "" : ", ") + std::to_string(at[i]);
      if (i + 1 == at.size() || at[i + 1] != at[i] + 1) runs += "-" + std::to_string(at[i] + 1);
    }
    return runs.empty() ? "none" : runs;
  }

  /// Minimum over frames of topocoords::chain_distance(chain a, chain b); +inf without frames
  /// holding both chains.
  double min_distance(std::size_t a, std::size_t b) const {
    double best = std::numeric_limits<double>::infinity();
    for (const Frame& fr : frames_)
      if (a < fr.size() && b < fr.size())
        best = std::min(best, static_cast<double>(topocoords::chain_distance(fr[a], fr[b])));
    return best;
  }

 private:
  static double pair_radius(const std::pair<std::size_t, std::size_t>& p,
                            const std::vector<double>& radii) {
    const auto r = [&](std::size_t c) { return c < radii.size() ? radii[c] : 0.0; };
    return r(p.first) + r(p.second);
  }
  /// visit(f, swept_contact) for every frame pair (f, f + 1) holding chains a and b in the same
  /// sizes (the single frame (0, 0) of a one-frame motion).
  template <class Visit>
  void for_each_sweep(std::size_t a, std::size_t b, double radius, Visit&& visit) const {
    auto has = [&](std::size_t f) { return a < frames_[f].size() && b < frames_[f].size(); };
    if (frames_.size() == 1 && has(0)) {
      const Frame& fr = frames_[0];
      visit(0, topocoords::swept_contact(fr[a], fr[a], fr[b], fr[b], radius));
      return;
    }
    for (std::size_t f = 0; f + 1 < frames_.size(); ++f) {
      if (!has(f) || !has(f + 1)) continue;
      const Frame &f0 = frames_[f], &f1 = frames_[f + 1];
      if (f0[a].cols() != f1[a].cols() || f0[b].cols() != f1[b].cols()) continue;
      visit(f, topocoords::swept_contact(f0[a], f1[a], f0[b], f1[b], radius));
    }
  }

  std::vector<Frame> frames_;
};

// ---- SVG --------------------------------------------------------------------------------------

/// What svg_motions draws.
struct SvgOptions {
  std::string title, subtitle;
  /// Titles of the rows (one per motion; missing ones are empty).
  std::vector<std::string> row_titles;
  /// Names of the chains for the legend (chain c of every row; missing ones are "chain c").
  std::vector<std::string> chain_names;
  /// Snapshots per row, evenly spaced from the first frame to the last (>= 1).
  int snapshots = 6;
  /// Optional: the frames to show in row r (row_frames[r], any count; frames past the end are
  /// clamped to the last); rows without an entry, or with an empty one, use `snapshots`.
  std::vector<std::vector<std::size_t>> row_frames;
  /// Frames drawn as faint trails between two snapshots (0: none).
  int trail = 4;
  /// Projection: rows 0, 1 give the picture's x (right) and y (up), row 2 the depth (larger is
  /// nearer the viewer; segments are painted far to near, with a white halo, so crossings
  /// show which segment is in front). Default: front view, x right, z up, -y towards the viewer.
  Eigen::Matrix3d view = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();
  double panel = 200;  ///< panel width and height in user units
  /// Optional: the colour of chain c is palette entry colours[c] (0-9, 8 grey; missing
  /// entries: c % 10). The legend lists each colour once, with the name of its
  /// first chain (e.g. one "chair" entry for 18 grey pipes).
  std::vector<std::size_t> colours;
};

/// SvgOptions::view for a viewer at `elevation_deg` above the xy-plane and `azimuth_deg` from +x
/// towards +y (z up, looking at the origin): rows right, up and the direction to the viewer.
inline Eigen::Matrix3d view_from(double elevation_deg, double azimuth_deg) {
  const double deg = 3.14159265358979323846 / 180;
  const double e = elevation_deg * deg, a = azimuth_deg * deg;
  const Eigen::Vector3d v(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
  const Eigen::Vector3d right = Eigen::Vector3d::UnitZ().cross(v).normalized();
  Eigen::Matrix3d view;
  view.row(0) = right.transpose();
  view.row(1) = v.cross(right).transpose();
  view.row(2) = v.transpose();
  return view;
}

namespace detail_motion {

/// Palette entry k (0-9: a qualitative palette, 8 grey) at lightness t in [0, 1] (0: full
/// colour, 1: white).
inline std::string chain_colour(std::size_t k, double t) {
  static const int pal[10][3] = {{31, 119, 180}, {214, 39, 40},  {44, 160, 44},  {148, 103, 189},
                                 {255, 127, 14}, {23, 190, 207}, {140, 86, 75},  {227, 119, 194},
                                 {127, 127, 127}, {188, 189, 34}};
  const int* p = pal[k % 10];
  t = std::max(0.0, std::min(1.0, t));
  char buf[8];
  auto mix = [t](int v) { return static_cast<int>(std::lround(v + (255 - v) * t)) & 0xff; };
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", mix(p[0]), mix(p[1]), mix(p[2]));
  return buf;
}

}  // namespace detail_motion

/// A picture of one or more motions: one row per motion, `snapshots` panels per row (frame
/// number above each), every chain in its colour with its points as dots and its root as a
/// ring; faint, lighter trails show the frames since the previous snapshot (time as lightness).
/// All panels share one scale and one projection so rows compare directly.
inline svg::Document svg_motions(const std::vector<const Motion*>& rows, const SvgOptions& opt) {
  const auto colour_of = [&opt](std::size_t c) { return c < opt.colours.size() ? opt.colours[c] : c % 10; };
  // The frames of each row's panels.
  std::vector<std::vector<std::size_t>> shown(rows.size());
  int K = 1;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const std::size_t n = rows[r]->frames();
    if (n == 0) continue;
    if (r < opt.row_frames.size() && !opt.row_frames[r].empty()) {
      for (std::size_t f : opt.row_frames[r]) shown[r].push_back(std::min(f, n - 1));
    } else {
      const int k = std::max(1, opt.snapshots);
      for (int i = 0; i < k; ++i)
        shown[r].push_back(k == 1 ? n - 1
                                  : static_cast<std::size_t>(std::lround(
                                        static_cast<double>(n - 1) * i / (k - 1))));
    }
    K = std::max(K, static_cast<int>(shown[r].size()));
  }
  const double P = opt.panel, gap = 10, left = 10, top = 52, row_head = 20;
  // Common bounding box of the projected points.
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  std::size_t max_chains = 0;
  for (const Motion* m : rows)
    for (std::size_t f = 0; f < m->frames(); ++f) {
      max_chains = std::max(max_chains, m->chains(f));
      for (const auto& C : m->frame(f)) {
        const Eigen::Matrix3Xd Q = opt.view * C;
        for (Eigen::Index k = 0; k < Q.cols(); ++k) {
          x0 = std::min(x0, Q(0, k));
          x1 = std::max(x1, Q(0, k));
          y0 = std::min(y0, Q(1, k));
          y1 = std::max(y1, Q(1, k));
        }
      }
    }
  if (!(x1 >= x0)) x0 = y0 = -1, x1 = y1 = 1;
  const double span = std::max({x1 - x0, y1 - y0, 1e-9}) * 1.08;
  const double cx = (x0 + x1) / 2, cy = (y0 + y1) / 2, s = (P - 8) / span;
  const double W = left * 2 + K * P + (K - 1) * gap;
  const double H = top + static_cast<double>(rows.size()) * (P + row_head + gap) + 24;
  svg::Document doc(std::max(W, 420.0), H);
  doc.text(left, 20, opt.title, 15, "start", "font-weight=\"bold\"");
  doc.text(left, 38, opt.subtitle, 11);

  struct Seg {
    double depth, ax, ay, bx, by;
    std::string colour;
    double width;
  };
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const Motion& m = *rows[r];
    const double ry = top + static_cast<double>(r) * (P + row_head + gap);
    doc.text(left, ry + 13, r < opt.row_titles.size() ? opt.row_titles[r] : "", 12, "start",
             "font-weight=\"bold\"");
    if (m.frames() == 0) continue;
    std::size_t prev_snap = 0;
    for (std::size_t k = 0; k < shown[r].size(); ++k) {
      const std::size_t f = shown[r][k];
      const double px = left + static_cast<double>(k) * (P + gap), py = ry + row_head;
      doc.rect(px, py, P, P, "#fafafa", "stroke=\"#ccc\" stroke-width=\"1\"");
      doc.text(px + 4, py + 12, "frame " + std::to_string(f), 10, "start", "fill=\"#555\"");
      auto to_x = [&](double x) { return px + P / 2 + (x - cx) * s; };
      auto to_y = [&](double y) { return py + P / 2 - (y - cy) * s; };
      std::vector<Seg> segs;
      // Trails: frames between the previous snapshot and this one, lighter the older.
      if (opt.trail > 0 && f > prev_snap) {
        for (int t = 1; t <= opt.trail; ++t) {
          const double u = static_cast<double>(t) / (opt.trail + 1);
          const std::size_t g =
              prev_snap + static_cast<std::size_t>(std::lround(u * static_cast<double>(f - prev_snap)));
          if (g >= f) continue;
          for (std::size_t c = 0; c < m.chains(g); ++c) {
            const Eigen::Matrix3Xd Q = opt.view * m.chain(g, c);
            for (Eigen::Index i = 0; i + 1 < Q.cols(); ++i)
              segs.push_back({-1e300, to_x(Q(0, i)), to_y(Q(1, i)), to_x(Q(0, i + 1)),
                              to_y(Q(1, i + 1)), detail_motion::chain_colour(colour_of(c), 0.55 + 0.35 * (1 - u)),
                              1.2});
          }
        }
      }
      const std::size_t n_trail = segs.size();
      // Each segment in short pieces, so that painting far to near orders crossings locally.
      const int pieces = 4;
      for (std::size_t c = 0; c < m.chains(f); ++c) {
        const Eigen::Matrix3Xd Q = opt.view * m.chain(f, c);
        for (Eigen::Index i = 0; i + 1 < Q.cols(); ++i)
          for (int h = 0; h < pieces; ++h) {
            const Eigen::Vector3d a = Q.col(i) + (Q.col(i + 1) - Q.col(i)) * h / pieces;
            const Eigen::Vector3d b = Q.col(i) + (Q.col(i + 1) - Q.col(i)) * (h + 1) / pieces;
            segs.push_back({(a(2) + b(2)) / 2, to_x(a(0)), to_y(a(1)), to_x(b(0)), to_y(b(1)),
                            detail_motion::chain_colour(colour_of(c), 0), 2.6});
          }
      }
      for (std::size_t i = 0; i < n_trail; ++i)
        doc.line(segs[i].ax, segs[i].ay, segs[i].bx, segs[i].by, segs[i].colour, segs[i].width,
                 "stroke-linecap=\"round\"");
      std::vector<Seg> front(segs.begin() + static_cast<std::ptrdiff_t>(n_trail), segs.end());
      std::stable_sort(front.begin(), front.end(),
                       [](const Seg& a, const Seg& b) { return a.depth < b.depth; });
      for (const Seg& g : front) {
        doc.line(g.ax, g.ay, g.bx, g.by, "white", g.width + 3);
        doc.line(g.ax, g.ay, g.bx, g.by, g.colour, g.width, "stroke-linecap=\"round\"");
      }
      for (std::size_t c = 0; c < m.chains(f); ++c) {
        const Eigen::Matrix3Xd Q = opt.view * m.chain(f, c);
        if (Q.cols() > 0)
          doc.circle(to_x(Q(0, 0)), to_y(Q(1, 0)), 3.2, "white", detail_motion::chain_colour(colour_of(c), 0));
      }
      prev_snap = f;
    }
  }
  // Legend.
  double lx = left;
  const double ly = H - 10;
  std::vector<std::size_t> listed;
  for (std::size_t c = 0; c < max_chains; ++c) {
    if (std::find(listed.begin(), listed.end(), colour_of(c)) != listed.end()) continue;
    listed.push_back(colour_of(c));
    const std::string name = c < opt.chain_names.size() ? opt.chain_names[c] : "chain " + std::to_string(c);
    doc.line(lx, ly - 4, lx + 18, ly - 4, detail_motion::chain_colour(colour_of(c), 0), 3);
    doc.text(lx + 22, ly, name, 10);
    lx += 34 + 6.5 * static_cast<double>(name.size());
  }
  doc.text(lx + 10, ly, "(lighter = earlier frames; ring = root; nearer segments drawn on top)", 10,
           "start", "fill=\"#555\"");
  return doc;
}

// ---- command line -----------------------------------------------------------------------------

/// The examples' options. ok = false after an unknown option or a missing value (error says
/// which); help = true after --help / -h.
struct Options {
  std::string frames_path, svg_path;
  bool quiet = false, help = false, ok = true;
  std::string error;
};

/// `path` with `suffix` inserted before the extension of its last component ("out.csv",
/// "_joint" -> "out_joint.csv"; "dir.d/out" -> "dir.d/out_joint"): the name of one of several
/// motions an example writes for one --frames PATH.
inline std::string frames_path_with_suffix(const std::string& path, const std::string& suffix) {
  const std::size_t slash = path.find_last_of('/');
  const std::size_t dot = path.find_last_of('.');
  const bool has_ext = dot != std::string::npos && (slash == std::string::npos || dot > slash + 1);
  if (!has_ext) return path + suffix;
  return path.substr(0, dot) + suffix + path.substr(dot);
}

/// An example's own integer option: `--name N` sets *value (N a non-negative integer).
struct IntOption {
  const char* name;
  long* value;
};

/// Parses --frames PATH, --svg PATH, --quiet, --help and the example's integer options. Prints
/// `usage` (with argv[0]) to stderr on an error or to stdout on --help; the caller returns 2 / 0
/// then.
inline Options parse_options(int argc, char** argv, const char* usage,
                             const std::vector<IntOption>& int_options = {}) {
  Options o;
  for (int k = 1; k < argc; ++k) {
    const char* a = argv[k];
    const IntOption* own = nullptr;
    for (const IntOption& io : int_options)
      if (std::strcmp(a, io.name) == 0) own = &io;
    if (own != nullptr) {
      char* end = nullptr;
      const long v = k + 1 < argc ? std::strtol(argv[k + 1], &end, 10) : -1;
      if (k + 1 >= argc || end == argv[k + 1] || *end != '\0' || v < 0) {
        o.ok = false;
        o.error = std::string(a) + " needs a non-negative integer";
        break;
      }
      *own->value = v;
      ++k;
    } else if ((std::strcmp(a, "--frames") == 0 || std::strcmp(a, "--svg") == 0) && k + 1 < argc) {
      (a[2] == 'f' ? o.frames_path : o.svg_path) = argv[++k];
    } else if (std::strcmp(a, "--quiet") == 0) {
      o.quiet = true;
    } else if (std::strcmp(a, "--help") == 0 || std::strcmp(a, "-h") == 0) {
      o.help = true;
    } else {
      o.ok = false;
      o.error = std::string("unknown option or missing value: ") + a;
      break;
    }
  }
  if (!o.ok) std::fprintf(stderr, "%s\nusage: %s %s\n", o.error.c_str(), argv[0], usage);
  if (o.help) std::printf("usage: %s %s\n", argv[0], usage);
  return o;
}

}  // namespace topocoords_examples
