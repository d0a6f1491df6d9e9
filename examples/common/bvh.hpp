// examples/common/bvh.hpp — a BVH (Biovision Hierarchy) motion-capture reader and writer for the
// examples, never part of the library (the library has no I/O). It parses a file into a BvhClip,
// writes one back, and gives the world positions of the joints and End Sites of a frame.
// Conventions (channels, rotation order, units, Y up, End Site names) and the shipped clip:
// docs/mocap.md.
//
// API (namespace topocoords_examples):
//
//   BvhParseResult r = bvh_read_file(path);   // or bvh_parse(text); r.ok, else r.error is
//                                              // "line N: what" (r.line = N, 0 if no line)
//   const BvhClip& clip = r.clip;              // joints (End Sites included), frames, frame_time
//   std::string text = bvh_write(clip);        // "" when bvh_check(clip) is not ""
//   std::string why  = bvh_check(clip);        // "" when the clip is consistent
//   BvhPose pose = bvh_pose(clip, f);          // world rotations and positions of frame f
//   Eigen::Matrix3Xd P = bvh_joint_positions(clip, f);   // 3 x num_joints (End Sites too)
//   int head_top = bvh_find_joint(clip, "CC_Base_Head_end");   // -1 if absent
//   double h = bvh_height(clip, f);            // max y - min y of frame f's points
//   bvh_scale(clip, 0.01);                     // lengths x 0.01 (centimetres to metres)
//   bvh_scale_to_height(clip, 1.70, f);        // lengths scaled so that bvh_height is 1.70
//   Eigen::Matrix3Xd Pz = bvh_to_z_up(P);      // Y up to the library's Z up: (x, -z, y)
#pragma once

#include <charconv>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_set>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace topocoords_examples {

/// One channel of a joint: a translation along, or a rotation about, an axis of the parent's
/// frame (translations) or of the joint's frame as rotated so far (rotations). Angles in degrees.
enum class BvhChannel { Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation };

/// The channel's name as BVH spells it ("Xposition", ..., "Zrotation").
inline const char* bvh_channel_name(BvhChannel channel) {
  switch (channel) {
    case BvhChannel::Xposition:
      return "Xposition";
    case BvhChannel::Yposition:
      return "Yposition";
    case BvhChannel::Zposition:
      return "Zposition";
    case BvhChannel::Xrotation:
      return "Xrotation";
    case BvhChannel::Yrotation:
      return "Yrotation";
    case BvhChannel::Zrotation:
      return "Zrotation";
  }
  return "?";
}

/// True for Xrotation, Yrotation, Zrotation.
inline bool bvh_channel_is_rotation(BvhChannel channel) {
  return channel == BvhChannel::Xrotation || channel == BvhChannel::Yrotation ||
         channel == BvhChannel::Zrotation;
}

/// 0, 1, 2 for the channel's axis x, y, z.
inline int bvh_channel_axis(BvhChannel channel) {
  switch (channel) {
    case BvhChannel::Xposition:
    case BvhChannel::Xrotation:
      return 0;
    case BvhChannel::Yposition:
    case BvhChannel::Yrotation:
      return 1;
    case BvhChannel::Zposition:
    case BvhChannel::Zrotation:
      return 2;
  }
  return 0;
}

/// A ROOT, JOINT or End Site of the hierarchy.
struct BvhJoint {
  std::string name;                                  ///< End Sites: "<parent's name>_end"
  int parent = -1;                                   ///< index in BvhClip::joints, -1 for a ROOT
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  ///< in the parent's frame, file units
  std::vector<BvhChannel> channels;                  ///< in file order (End Sites: none)
  Eigen::Index first_channel = 0;                    ///< column of its first channel in frames
  bool is_end_site = false;
};

/// A parsed BVH file. `joints` are in file order (pre-order: a parent before its children, a
/// subtree contiguous); `frames` is num_frames x num_channels, row f the MOTION line of frame f,
/// columns in the order the hierarchy lists the channels (joint j's are first_channel ...).
struct BvhClip {
  std::vector<BvhJoint> joints;
  Eigen::MatrixXd frames;
  double frame_time = 0;  ///< seconds per frame

  Eigen::Index num_frames() const { return frames.rows(); }
  Eigen::Index num_channels() const {
    Eigen::Index n = 0;
    for (const BvhJoint& joint : joints) n += static_cast<Eigen::Index>(joint.channels.size());
    return n;
  }
  int num_joints() const { return static_cast<int>(joints.size()); }
};

/// What bvh_parse and bvh_read_file return: ok and the clip, or an error "line N: what" (line
/// N of the text, 1-based, also in `line`; 0 when the error has no line, e.g. an unreadable file).
struct BvhParseResult {
  bool ok = false;
  std::string error;
  std::size_t line = 0;
  BvhClip clip;
};

/// World frames of one frame of a clip: rotations[j] maps joint j's frame to the world (an End
/// Site has its parent's), column j of positions is its origin, in file units, Y up.
struct BvhPose {
  std::vector<Eigen::Matrix3d> rotations;
  Eigen::Matrix3Xd positions;
};

namespace bvh_detail {

inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\v' || c == '\f'; }

/// A line with at least one token; `number` is 1-based. Tokens view the parsed text.
struct Line {
  std::size_t number;
  std::vector<std::string_view> tokens;
};

/// Splits text into lines (LF, CRLF or CR) and lines into whitespace-separated tokens. A UTF-8
/// byte-order mark at the start is skipped. Lines without tokens are dropped; `last_line` is
/// the number of the last line with a token (1 for a text without one), where errors at the
/// end of the text point.
inline std::vector<Line> tokenize(std::string_view text, std::size_t& last_line) {
  std::vector<Line> lines;
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::size_t number = 1, i = 0;
  Line current{1, {}};
  while (i < text.size()) {
    const char c = text[i];
    if (c == '\n' || c == '\r') {
      if (!current.tokens.empty()) lines.push_back(std::move(current));
      current = Line{++number, {}};
      i += (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ? 2 : 1;
    } else if (is_space(c)) {
      ++i;
    } else {
      const std::size_t start = i;
      while (i < text.size() && !is_space(text[i]) && text[i] != '\n' && text[i] != '\r') ++i;
      current.tokens.push_back(text.substr(start, i - start));
    }
  }
  if (!current.tokens.empty()) lines.push_back(std::move(current));
  last_line = lines.empty() ? 1 : lines.back().number;
  return lines;
}

/// The token for an error message: quoted, at most 32 bytes, non-printable bytes as \xNN.
inline std::string quote(std::string_view token) {
  static const char* hex = "0123456789abcdef";
  std::string out = "'";
  const std::size_t n = token.size() < 32 ? token.size() : 32;
  for (std::size_t i = 0; i < n; ++i) {
    const auto byte = static_cast<unsigned char>(token[i]);
    if (byte >= 0x20 && byte < 0x7f) {
      out += static_cast<char>(byte);
    } else {
      out += "\\x";
      out += hex[byte >> 4];
      out += hex[byte & 0xf];
    }
  }
  if (token.size() > n) out += "...";
  return out + "'";
}

/// A finite decimal number ("12", "-0.5", "1e-3"; a leading '+' is allowed), locale-free.
inline bool parse_number(std::string_view token, double& value) {
  if (!token.empty() && token.front() == '+') {
    token.remove_prefix(1);
    if (!token.empty() && (token.front() == '+' || token.front() == '-')) return false;
  }
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value, std::chars_format::general);
  return ec == std::errc() && ptr == end && std::isfinite(value);
}

/// A non-negative integer in [0, max].
inline bool parse_count(std::string_view token, long long max, long long& value) {
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  return !token.empty() && ec == std::errc() && ptr == end && value >= 0 && value <= max;
}

inline bool parse_channel(std::string_view name, BvhChannel& channel) {
  static const BvhChannel all[] = {BvhChannel::Xposition, BvhChannel::Yposition,
                                   BvhChannel::Zposition, BvhChannel::Xrotation,
                                   BvhChannel::Yrotation, BvhChannel::Zrotation};
  for (BvhChannel c : all)
    if (name == bvh_channel_name(c)) {
      channel = c;
      return true;
    }
  return false;
}

/// The parser: a state machine over the lines, no recursion (deep nesting cannot overflow the
/// stack), no allocation sized by a count read from the file.
class Parser {
 public:
  explicit Parser(std::string_view text) : lines_(tokenize(text, last_line_)) {}

  BvhParseResult run() {
    if (parse_hierarchy() && parse_motion()) {
      result_.ok = true;
      result_.error.clear();
      result_.line = 0;
    } else {
      result_.clip = BvhClip{};
    }
    return std::move(result_);
  }

 private:
  /// An open joint block: which joint, and what it has read (0: nothing, 1: OFFSET, 2:
  /// CHANNELS; End Sites stop at 1).
  struct Open {
    int joint;
    int stage;
  };

  bool fail(std::size_t line, const std::string& what) {
    result_.ok = false;
    result_.line = line;
    result_.error = "line " + std::to_string(line) + ": " + what;
    return false;
  }

  const std::string& joint_name(int j) const {
    return result_.clip.joints[static_cast<std::size_t>(j)].name;
  }

  /// Adds a ROOT / JOINT / End Site declared on `line`; it waits for its '{' unless the line
  /// ends with one.
  bool declare(const Line& line) {
    const std::string_view keyword = line.tokens[0];
    std::vector<std::string_view> rest(line.tokens.begin() + 1, line.tokens.end());
    const bool brace = !rest.empty() && rest.back() == "{";
    if (brace) rest.pop_back();
    BvhJoint joint;
    if (keyword == "End") {
      if (rest.size() != 1 || rest[0] != "Site")
        return fail(line.number, "expected 'End Site'" +
                                     (rest.empty() ? std::string()
                                                   : ", found 'End " + quote(rest[0]).substr(1)));
    } else if (rest.empty()) {
      return fail(line.number, std::string(keyword) + " without a name");
    } else if (rest.size() > 1) {
      return fail(line.number, std::string(keyword) + " name must be one word, found " +
                                   quote(rest[0]) + " then " + quote(rest[1]));
    } else if (rest[0] == "{" || rest[0] == "}") {
      return fail(line.number, std::string(keyword) + " without a name before " + quote(rest[0]));
    }
    if (keyword == "ROOT") {
      if (!open_.empty())
        return fail(line.number,
                    "ROOT inside " + quote(joint_name(open_.back().joint)) + " (missing '}'?)");
      joint.parent = -1;
    } else {
      if (open_.empty()) return fail(line.number, std::string(keyword) + " outside a ROOT's block");
      const Open& parent = open_.back();
      const BvhJoint& p = result_.clip.joints[static_cast<std::size_t>(parent.joint)];
      if (p.is_end_site)
        return fail(line.number, std::string(keyword) + " inside an End Site (missing '}'?)");
      if (parent.stage < 2)
        return fail(line.number, std::string(keyword) + " before the " +
                                     (parent.stage == 0 ? "OFFSET" : "CHANNELS") + " of " +
                                     quote(p.name));
      joint.parent = parent.joint;
    }
    if (keyword == "End") {
      joint.is_end_site = true;
      joint.name = joint_name(joint.parent) + "_end";
    } else {
      joint.name = std::string(rest[0]);
      if (!names_.insert(joint.name).second)
        return fail(line.number, "duplicate joint name " + quote(joint.name));
    }
    joint.first_channel = channels_;
    result_.clip.joints.push_back(std::move(joint));
    const int index = static_cast<int>(result_.clip.joints.size()) - 1;
    if (brace) {
      open_.push_back({index, 0});
    } else {
      pending_ = index;
      pending_line_ = line.number;
    }
    return true;
  }

  bool read_offset(const Line& line) {
    if (open_.empty()) return fail(line.number, "OFFSET outside a joint's block");
    Open& top = open_.back();
    if (top.stage != 0)
      return fail(line.number, "second OFFSET in " + quote(joint_name(top.joint)));
    if (line.tokens.size() != 4)
      return fail(line.number,
                  "OFFSET needs 3 numbers, found " + std::to_string(line.tokens.size() - 1));
    Eigen::Vector3d offset;
    for (int k = 0; k < 3; ++k)
      if (!parse_number(line.tokens[static_cast<std::size_t>(k) + 1], offset[k]))
        return fail(line.number, "OFFSET value " +
                                     quote(line.tokens[static_cast<std::size_t>(k) + 1]) +
                                     " is not a finite number");
    result_.clip.joints[static_cast<std::size_t>(top.joint)].offset = offset;
    top.stage = 1;
    return true;
  }

  bool read_channels(const Line& line) {
    if (open_.empty()) return fail(line.number, "CHANNELS outside a joint's block");
    Open& top = open_.back();
    BvhJoint& joint = result_.clip.joints[static_cast<std::size_t>(top.joint)];
    if (joint.is_end_site) return fail(line.number, "an End Site has no CHANNELS");
    if (top.stage == 0)
      return fail(line.number, "CHANNELS before the OFFSET of " + quote(joint.name));
    if (top.stage == 2) return fail(line.number, "second CHANNELS in " + quote(joint.name));
    long long count = 0;
    if (line.tokens.size() < 2 || !parse_count(line.tokens[1], 1 << 20, count))
      return fail(line.number, "CHANNELS needs a count (a non-negative integer)" +
                                   (line.tokens.size() < 2 ? std::string()
                                                           : ", found " + quote(line.tokens[1])));
    const std::size_t names = line.tokens.size() - 2;
    if (static_cast<std::size_t>(count) != names)
      return fail(line.number, "CHANNELS " + std::to_string(count) + " lists " +
                                   std::to_string(names) + " channel names");
    for (std::size_t k = 2; k < line.tokens.size(); ++k) {
      BvhChannel channel;
      if (!parse_channel(line.tokens[k], channel))
        return fail(line.number, "unknown channel name " + quote(line.tokens[k]) +
                                     " (expected X/Y/Z + position/rotation)");
      joint.channels.push_back(channel);
    }
    joint.first_channel = channels_;
    channels_ += static_cast<Eigen::Index>(names);
    top.stage = 2;
    return true;
  }

  bool close(const Line& line) {
    if (line.tokens.size() != 1)
      return fail(line.number, "unexpected " + quote(line.tokens[1]) + " after '}'");
    if (open_.empty()) return fail(line.number, "'}' without an open block");
    const Open& top = open_.back();
    const BvhJoint& joint = result_.clip.joints[static_cast<std::size_t>(top.joint)];
    if (top.stage == 0) return fail(line.number, "missing OFFSET in " + quote(joint.name));
    if (top.stage == 1 && !joint.is_end_site)
      return fail(line.number, "missing CHANNELS in " + quote(joint.name));
    open_.pop_back();
    return true;
  }

  bool parse_hierarchy() {
    if (lines_.empty()) return fail(last_line_, "empty file (expected HIERARCHY)");
    const Line& first = lines_[0];
    if (first.tokens[0] != "HIERARCHY")
      return fail(first.number, "expected HIERARCHY, found " + quote(first.tokens[0]));
    if (first.tokens.size() > 1)
      return fail(first.number, "unexpected " + quote(first.tokens[1]) + " after HIERARCHY");
    for (next_ = 1; next_ < lines_.size(); ++next_) {
      const Line& line = lines_[next_];
      const std::string_view keyword = line.tokens[0];
      if (pending_ >= 0) {
        if (keyword != "{")
          return fail(line.number, "missing '{' after " + quote(joint_name(pending_)) + " (line " +
                                       std::to_string(pending_line_) + "), found " +
                                       quote(keyword));
        if (line.tokens.size() > 1)
          return fail(line.number, "unexpected " + quote(line.tokens[1]) + " after '{'");
        open_.push_back({pending_, 0});
        pending_ = -1;
        continue;
      }
      bool ok = true;
      if (keyword == "ROOT" || keyword == "JOINT" || keyword == "End") {
        ok = declare(line);
      } else if (keyword == "OFFSET") {
        ok = read_offset(line);
      } else if (keyword == "CHANNELS") {
        ok = read_channels(line);
      } else if (keyword == "}") {
        ok = close(line);
      } else if (keyword == "{") {
        ok = fail(line.number, "'{' without a ROOT, JOINT or End Site before it");
      } else if (keyword == "MOTION") {
        if (line.tokens.size() > 1)
          return fail(line.number, "unexpected " + quote(line.tokens[1]) + " after MOTION");
        if (!open_.empty())
          return fail(line.number, "MOTION before the '}' of " +
                                       quote(joint_name(open_.back().joint)) + " (missing '}')");
        if (result_.clip.joints.empty())
          return fail(line.number, "empty hierarchy: no ROOT before MOTION");
        ++next_;
        return true;
      } else {
        ok = fail(line.number, "unknown keyword " + quote(keyword));
      }
      if (!ok) return false;
    }
    if (pending_ >= 0)
      return fail(last_line_,
                  "unexpected end of file: missing '{' after " + quote(joint_name(pending_)));
    if (!open_.empty())
      return fail(last_line_, "unexpected end of file: missing '}' of " +
                                  quote(joint_name(open_.back().joint)));
    if (result_.clip.joints.empty())
      return fail(last_line_, "unexpected end of file: empty hierarchy and no MOTION");
    return fail(last_line_, "unexpected end of file: missing MOTION");
  }

  bool parse_motion() {
    if (next_ >= lines_.size())
      return fail(last_line_, "unexpected end of file: missing 'Frames: <count>'");
    const Line& frames_line = lines_[next_++];
    long long declared = 0;
    if (frames_line.tokens[0] != "Frames:" || frames_line.tokens.size() != 2 ||
        !parse_count(frames_line.tokens[1], std::numeric_limits<int>::max(), declared))
      return fail(frames_line.number, "expected 'Frames: <count>' (a non-negative integer)");
    if (next_ >= lines_.size())
      return fail(last_line_, "unexpected end of file: missing 'Frame Time: <seconds>'");
    const Line& time_line = lines_[next_++];
    double frame_time = 0;
    if (time_line.tokens.size() != 3 || time_line.tokens[0] != "Frame" ||
        time_line.tokens[1] != "Time:" || !parse_number(time_line.tokens[2], frame_time))
      return fail(time_line.number, "expected 'Frame Time: <seconds>' (a finite number)");
    if (!(frame_time > 0))
      return fail(time_line.number,
                  "Frame Time must be positive, found " + quote(time_line.tokens[2]));
    const auto columns = static_cast<std::size_t>(channels_);
    std::vector<double> values;
    long long rows = 0;
    for (; next_ < lines_.size(); ++next_) {
      const Line& line = lines_[next_];
      if (rows == declared)
        return fail(line.number, "more frame rows than 'Frames: " + std::to_string(declared) + "'");
      if (line.tokens.size() != columns)
        return fail(line.number, "frame row " + std::to_string(rows) + " has " +
                                     std::to_string(line.tokens.size()) +
                                     " values, the hierarchy has " + std::to_string(columns) +
                                     " channels");
      for (std::size_t k = 0; k < columns; ++k) {
        double value = 0;
        if (!parse_number(line.tokens[k], value))
          return fail(line.number, "frame row " + std::to_string(rows) + ", value " +
                                       std::to_string(k) + ": " + quote(line.tokens[k]) +
                                       " is not a finite number");
        values.push_back(value);
      }
      ++rows;
    }
    // With no channels a frame row is an empty line, which the tokenizer drops.
    if (rows != declared && columns > 0)
      return fail(last_line_, "'Frames: " + std::to_string(declared) +
                                  "' but the file ends after " + std::to_string(rows) +
                                  " frame rows");
    BvhClip& clip = result_.clip;
    clip.frame_time = frame_time;
    clip.frames.resize(static_cast<Eigen::Index>(declared), channels_);
    if (columns > 0)
      clip.frames =
          Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
              values.data(), static_cast<Eigen::Index>(declared), channels_);
    return true;
  }

  std::size_t last_line_ = 0;
  std::vector<Line> lines_;
  std::size_t next_ = 0;
  std::vector<Open> open_;
  int pending_ = -1;
  std::size_t pending_line_ = 0;
  Eigen::Index channels_ = 0;
  std::unordered_set<std::string> names_;
  BvhParseResult result_;
};

/// Shortest text that parses back to the same double, without an exponent.
inline void append_number(std::string& out, double value) {
  char buffer[512];
  const auto [ptr, ec] =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed);
  if (ec == std::errc()) out.append(buffer, ptr);
}

inline Eigen::Matrix3d axis_rotation(int axis, double degrees) {
  constexpr double kPi = 3.14159265358979323846;
  const double angle = degrees * (kPi / 180.0);
  const double c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3d r;
  if (axis == 0) {
    r << 1, 0, 0, 0, c, -s, 0, s, c;
  } else if (axis == 1) {
    r << c, 0, s, 0, 1, 0, -s, 0, c;
  } else {
    r << c, -s, 0, s, c, 0, 0, 0, 1;
  }
  return r;
}

inline bool is_one_word(const std::string& name) {
  if (name.empty() || name == "{" || name == "}") return false;
  for (char c : name)
    if (is_space(c) || c == '\n' || c == '\r') return false;
  return true;
}

}  // namespace bvh_detail

/// Parses BVH text: HIERARCHY (ROOT / JOINT / End Site blocks with OFFSET and CHANNELS, in any
/// channel order and count), then MOTION (Frames, Frame Time, one line of values per frame).
/// Whitespace of any kind and LF / CRLF / CR line ends are accepted; each statement is one line.
/// Never throws; malformed text gives ok = false and "line N: what".
inline BvhParseResult bvh_parse(std::string_view text) { return bvh_detail::Parser(text).run(); }

/// Reads and parses a BVH file; an unreadable file gives ok = false with line 0.
inline BvhParseResult bvh_read_file(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) {
    BvhParseResult result;
    result.error = "cannot open '" + path + "'";
    return result;
  }
  std::ostringstream text;
  text << file.rdbuf();
  if (file.bad()) {
    BvhParseResult result;
    result.error = "cannot read '" + path + "'";
    return result;
  }
  return bvh_parse(text.str());
}

/// "" when the clip is consistent (what bvh_write, bvh_pose and bvh_scale need), else what is
/// wrong: joints in pre-order with valid parents (End Sites leaves without channels), one-word
/// joint names, first_channel the running channel count, frames with that many columns, finite
/// offsets and values, a positive finite frame time.
inline std::string bvh_check(const BvhClip& clip) {
  if (clip.joints.empty()) return "no joints";
  std::vector<int> path;  // the ancestors of the joint being checked, root first
  Eigen::Index channels = 0;
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    const std::string which = "joint " + std::to_string(j) + " ('" + joint.name + "')";
    if (joint.parent < -1 || joint.parent >= static_cast<int>(j))
      return which + ": parent " + std::to_string(joint.parent) + " is not an earlier joint";
    while (!path.empty() && path.back() != joint.parent) path.pop_back();
    if (joint.parent >= 0 && path.empty())
      return which + ": not in pre-order (its parent's subtree was already closed)";
    if (joint.parent >= 0 && clip.joints[static_cast<std::size_t>(joint.parent)].is_end_site)
      return which + ": its parent is an End Site";
    if (joint.is_end_site && joint.parent < 0) return which + ": an End Site without a parent";
    if (joint.is_end_site && !joint.channels.empty()) return which + ": an End Site with channels";
    if (!joint.is_end_site && !bvh_detail::is_one_word(joint.name))
      return which + ": a name must be one word without spaces or braces";
    if (!joint.offset.allFinite()) return which + ": offset is not finite";
    if (joint.first_channel != channels)
      return which + ": first_channel " + std::to_string(joint.first_channel) + ", expected " +
             std::to_string(channels);
    channels += static_cast<Eigen::Index>(joint.channels.size());
    path.push_back(static_cast<int>(j));
  }
  if (clip.frames.cols() != channels)
    return "frames has " + std::to_string(clip.frames.cols()) + " columns, the joints have " +
           std::to_string(channels) + " channels";
  if (!clip.frames.allFinite()) return "frames holds a value that is not finite";
  if (!(clip.frame_time > 0) || !std::isfinite(clip.frame_time))
    return "frame_time is not positive and finite";
  return "";
}

/// The clip as BVH text (tab-indented, numbers in the shortest form that reads back exactly, so
/// bvh_parse(bvh_write(c)) equals c; End Site names are not written and read back as
/// "<parent>_end"). "" when bvh_check(clip) reports a problem.
inline std::string bvh_write(const BvhClip& clip) {
  if (!bvh_check(clip).empty()) return "";
  std::string out = "HIERARCHY\n";
  std::vector<int> path;
  auto indent = [&](std::size_t depth) { out.append(depth, '\t'); };
  auto close_to = [&](int parent) {
    while (!path.empty() && path.back() != parent) {
      path.pop_back();
      indent(path.size());
      out += "}\n";
    }
  };
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    close_to(joint.parent);
    indent(path.size());
    if (joint.is_end_site) {
      out += "End Site\n";
    } else {
      out += (joint.parent < 0 ? "ROOT " : "JOINT ") + joint.name + "\n";
    }
    indent(path.size());
    out += "{\n";
    indent(path.size() + 1);
    out += "OFFSET";
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      bvh_detail::append_number(out, joint.offset[k]);
    }
    out += '\n';
    if (!joint.is_end_site) {
      indent(path.size() + 1);
      out += "CHANNELS " + std::to_string(joint.channels.size());
      for (BvhChannel channel : joint.channels) (out += ' ') += bvh_channel_name(channel);
      out += '\n';
    }
    path.push_back(static_cast<int>(j));
  }
  close_to(-1);
  out += "MOTION\nFrames: " + std::to_string(clip.num_frames()) + "\nFrame Time: ";
  bvh_detail::append_number(out, clip.frame_time);
  out += '\n';
  for (Eigen::Index f = 0; f < clip.frames.rows(); ++f) {
    for (Eigen::Index c = 0; c < clip.frames.cols(); ++c) {
      if (c > 0) out += ' ';
      bvh_detail::append_number(out, clip.frames(f, c));
    }
    out += '\n';
  }
  return out;
}

/// Index of the first joint (or End Site, "<parent>_end") called `name`; -1 if none.
inline int bvh_find_joint(const BvhClip& clip, std::string_view name) {
  for (std::size_t j = 0; j < clip.joints.size(); ++j)
    if (clip.joints[j].name == name) return static_cast<int>(j);
  return -1;
}

/// Forward kinematics of frame `frame`. Joint j's local transform is a translation by its
/// OFFSET plus its position channels (along the parent's axes), then its rotation channels
/// applied in the order listed, each about the joint's current (intrinsic) axis: "Zrotation
/// Xrotation Yrotation" is R = Rz * Rx * Ry. World: R_j = R_parent R, p_j = p_parent + R_parent
/// t. Empty (no columns, no rotations) when bvh_check(clip) fails or the frame is out of range.
inline BvhPose bvh_pose(const BvhClip& clip, Eigen::Index frame) {
  BvhPose pose;
  if (frame < 0 || frame >= clip.num_frames() || !bvh_check(clip).empty()) {
    pose.positions.resize(3, 0);
    return pose;
  }
  const std::size_t n = clip.joints.size();
  pose.rotations.resize(n);
  pose.positions.resize(3, static_cast<Eigen::Index>(n));
  for (std::size_t j = 0; j < n; ++j) {
    const BvhJoint& joint = clip.joints[j];
    Eigen::Vector3d translation = joint.offset;
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    for (std::size_t k = 0; k < joint.channels.size(); ++k) {
      const double value = clip.frames(frame, joint.first_channel + static_cast<Eigen::Index>(k));
      const BvhChannel channel = joint.channels[k];
      if (bvh_channel_is_rotation(channel)) {
        rotation = rotation * bvh_detail::axis_rotation(bvh_channel_axis(channel), value);
      } else {
        translation[bvh_channel_axis(channel)] += value;
      }
    }
    const auto column = static_cast<Eigen::Index>(j);
    if (joint.parent < 0) {
      pose.rotations[j] = rotation;
      pose.positions.col(column) = translation;
    } else {
      const auto parent = static_cast<std::size_t>(joint.parent);
      pose.rotations[j] = pose.rotations[parent] * rotation;
      pose.positions.col(column) =
          pose.positions.col(joint.parent) + pose.rotations[parent] * translation;
    }
  }
  return pose;
}

/// World positions of every joint and End Site at `frame`: 3 x num_joints, column j is
/// clip.joints[j], file units, Y up. 3 x 0 when bvh_pose is empty.
inline Eigen::Matrix3Xd bvh_joint_positions(const BvhClip& clip, Eigen::Index frame) {
  return bvh_pose(clip, frame).positions;
}

/// Vertical extent of frame `frame`: max y - min y over all joints and End Sites (file units;
/// for a standing figure its height from the lowest foot point to the head top). NaN when
/// bvh_pose is empty.
inline double bvh_height(const BvhClip& clip, Eigen::Index frame = 0) {
  const Eigen::Matrix3Xd positions = bvh_joint_positions(clip, frame);
  if (positions.cols() == 0) return std::numeric_limits<double>::quiet_NaN();
  return positions.row(1).maxCoeff() - positions.row(1).minCoeff();
}

/// Multiplies every length by `factor` (offsets and position channels; angles unchanged). False,
/// and the clip unchanged, when factor is not positive and finite or bvh_check(clip) fails.
inline bool bvh_scale(BvhClip& clip, double factor) {
  if (!(factor > 0) || !std::isfinite(factor) || !bvh_check(clip).empty()) return false;
  for (BvhJoint& joint : clip.joints) {
    joint.offset *= factor;
    for (std::size_t k = 0; k < joint.channels.size(); ++k)
      if (!bvh_channel_is_rotation(joint.channels[k]))
        clip.frames.col(joint.first_channel + static_cast<Eigen::Index>(k)) *= factor;
  }
  return true;
}

/// Scales the clip so that bvh_height(clip, frame) is `height` (e.g. 1.70 for metres and a
/// 1.70 m figure). False, and the clip unchanged, when the height is not positive and finite or
/// the frame's extent is not positive.
inline bool bvh_scale_to_height(BvhClip& clip, double height, Eigen::Index frame = 0) {
  const double current = bvh_height(clip, frame);
  if (!(height > 0) || !std::isfinite(height) || !(current > 0)) return false;
  return bvh_scale(clip, height / current);
}

/// The rotation from BVH's Y-up world to the library's Z-up world (docs/kinematics.md: z up, x
/// forward, y left): +90 degrees about x, (x, y, z) -> (x, -z, y). A BVH figure facing +x with
/// its left towards -z (as the shipped clip) then faces +x with its left towards +y. World
/// rotations convert as R_z_up = M * R_y_up.
inline Eigen::Matrix3d bvh_y_up_to_z_up() {
  Eigen::Matrix3d m;
  m << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  return m;
}

/// Points (3 x N, Y up) in the library's Z-up convention: bvh_y_up_to_z_up() * points.
inline Eigen::Matrix3Xd bvh_to_z_up(const Eigen::Matrix3Xd& points_y_up) {
  return bvh_y_up_to_z_up() * points_y_up;
}

}  // namespace topocoords_examples
