// examples/common/sidecar.hpp — the sidecar of a frames CSV (never part of the library): what
// tools/viewer.html shows beside the points (chain names, capsule radii, rigid objects, writhe of
// tracked pairs over time). Written next to the CSV as PATH.json; the schema, version 1, is in
// docs/viewer.md ("The sidecar").
//
//   ex::SidecarInfo info;
//   info.chain_names = {"arm", "ring 0"};              // one per chain: the chain count
//   info.rigid = {false, true};                        // optional (empty: none rigid)
//   info.writhe.push_back(ex::writhe_series(motion, 0, 1, "arm / ring 0"));
//   ex::write_frames_sidecar(csv_path, info);          // writes csv_path + ".json"
//   ex::sidecar_for(motion, "title", names, {{0, 1}}, rigid)   // the same in one call
//   ex::write_motion(csv_path, motion, info)           // the CSV and its sidecar; prints an
//                                                      // error and returns false on failure
//
// JSON is written by hand: strings escaped (", \, control characters), numbers that read back
// exactly (at most 17 digits), NaN and infinities as null.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "common/motion.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords_examples {

/// One per-frame series of the plot: usually the writhe of a tracked chain pair.
struct WritheSeries {
  std::string name;
  /// The chain pair (0-based CSV chain indices), or -1, -1 when the series is not a pair's.
  long chain_a = -1, chain_b = -1;
  /// One value per frame; NaN or infinite values are written as null (a gap in the plot).
  std::vector<double> values;
};

/// What the sidecar holds. chain_names sets the chain count; radii and rigid are empty or have
/// one entry per chain (a radius <= 0 or NaN means "no capsule radius": a fixed line width).
struct SidecarInfo {
  std::string title;
  std::vector<std::string> chain_names;
  std::vector<double> radii;
  std::vector<bool> rigid;
  std::vector<WritheSeries> writhe;
  /// Seconds per frame for the viewer's clock (NaN: not written, the viewer uses 1/30 s).
  double frame_time = std::numeric_limits<double>::quiet_NaN();
};

/// The writhe of chains a and b in every frame of m (topocoords::writhe); NaN in frames that
/// lack either chain.
inline WritheSeries writhe_series(const Motion& m, std::size_t a, std::size_t b, std::string name) {
  WritheSeries s;
  s.name = std::move(name);
  s.chain_a = static_cast<long>(a);
  s.chain_b = static_cast<long>(b);
  s.values.reserve(m.frames());
  for (std::size_t f = 0; f < m.frames(); ++f)
    s.values.push_back(a < m.chains(f) && b < m.chains(f)
                           ? static_cast<double>(topocoords::writhe(m.chain(f, a), m.chain(f, b)))
                           : std::numeric_limits<double>::quiet_NaN());
  return s;
}

/// The usual sidecar of an example: a title, the chain names (their count is m's chain count),
/// optional rigid flags, and the writhe over m's frames of each listed chain pair, named
/// "name a / name b".
inline SidecarInfo sidecar_for(const Motion& m, std::string title, std::vector<std::string> names,
                               const std::vector<std::pair<std::size_t, std::size_t>>& pairs,
                               std::vector<bool> rigid = {}) {
  SidecarInfo info;
  info.title = std::move(title);
  info.chain_names = std::move(names);
  info.rigid = std::move(rigid);
  for (const auto& p : pairs) {
    const auto name = [&](std::size_t c) {
      return c < info.chain_names.size() ? info.chain_names[c] : "chain " + std::to_string(c);
    };
    info.writhe.push_back(
        writhe_series(m, p.first, p.second, name(p.first) + " / " + name(p.second)));
  }
  return info;
}

namespace detail_sidecar {

/// s as a JSON string literal (UTF-8 passes through; control characters as \u00XX).
inline std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto u = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      default:
        if (u < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(u));
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}

/// x with the fewest of 15, 16, 17 significant digits that read back as x; null when not
/// finite.
inline std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[32];
  for (int digits = 15; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  return buf;
}

}  // namespace detail_sidecar

/// The sidecar's JSON text (format "topocoords-frames-sidecar", version 1). Empty if radii or
/// rigid have a size other than 0 or chain_names.size().
inline std::string frames_sidecar_json(const SidecarInfo& info) {
  using detail_sidecar::json_number;
  using detail_sidecar::json_string;
  const std::size_t n = info.chain_names.size();
  if ((!info.radii.empty() && info.radii.size() != n) ||
      (!info.rigid.empty() && info.rigid.size() != n))
    return {};
  std::string j = "{\n  \"format\": \"topocoords-frames-sidecar\",\n  \"version\": 1";
  if (!info.title.empty()) j += ",\n  \"title\": " + json_string(info.title);
  if (std::isfinite(info.frame_time) && info.frame_time > 0)
    j += ",\n  \"frame_time\": " + json_number(info.frame_time);
  j += ",\n  \"chains\": [";
  for (std::size_t c = 0; c < n; ++c) {
    const double r = info.radii.empty() ? 0.0 : info.radii[c];
    j += c ? ",\n    " : "\n    ";
    j += "{\"name\": " + json_string(info.chain_names[c]) +
         ", \"radius\": " + (std::isfinite(r) && r > 0 ? json_number(r) : std::string("null")) +
         ", \"rigid\": " + (!info.rigid.empty() && info.rigid[c] ? "true" : "false") + "}";
  }
  j += n ? "\n  ]" : "]";
  j += ",\n  \"writhe\": [";
  for (std::size_t k = 0; k < info.writhe.size(); ++k) {
    const WritheSeries& s = info.writhe[k];
    j += k ? ",\n    " : "\n    ";
    j += "{\"name\": " + json_string(s.name) + ", \"chains\": ";
    j += s.chain_a >= 0 && s.chain_b >= 0
             ? "[" + std::to_string(s.chain_a) + ", " + std::to_string(s.chain_b) + "]"
             : std::string("null");
    j += ", \"values\": [";
    for (std::size_t f = 0; f < s.values.size(); ++f) {
      if (f) j += (f % 8 == 0) ? ",\n      " : ", ";
      j += json_number(s.values[f]);
    }
    j += "]}";
  }
  j += info.writhe.empty() ? "]" : "\n  ]";
  return j + "\n}\n";
}

/// Writes frames_sidecar_json(info) to csv_path + ".json". False if info is inconsistent (see
/// frames_sidecar_json) or the file cannot be written.
inline bool write_frames_sidecar(const std::string& csv_path, const SidecarInfo& info) {
  const std::string text = frames_sidecar_json(info);
  if (text.empty()) return false;
  std::FILE* f = std::fopen((csv_path + ".json").c_str(), "w");
  if (f == nullptr) return false;
  const bool wrote = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  return std::fclose(f) == 0 && wrote;
}

/// Writes motion's frames to csv_path (Motion::write_frames_csv) and the sidecar to csv_path +
/// ".json". On failure prints "cannot write ..." to stderr and returns false.
inline bool write_motion(const std::string& csv_path, const Motion& motion, const SidecarInfo& info) {
  if (!motion.write_frames_csv(csv_path)) {
    std::fprintf(stderr, "cannot write %s\n", csv_path.c_str());
    return false;
  }
  if (!write_frames_sidecar(csv_path, info)) {
    std::fprintf(stderr, "cannot write %s.json\n", csv_path.c_str());
    return false;
  }
  return true;
}

}  // namespace topocoords_examples
