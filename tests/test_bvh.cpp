// Tests of examples/common/bvh.hpp (the examples' BVH reader, not part of the library): forward
// kinematics against hand-computed poses, write/parse round trips, one error per kind of
// malformed input (each naming its line), truncations and seeded random mutations, and the
// shipped excerpt examples/data/cmu_002_05_excerpt.bvh (docs/mocap.md).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "common/bvh.hpp"

using namespace topocoords_examples;

namespace {

// A 3-joint chain. Frame 0 uses right angles, so its pose is computed by hand below; frame 1
// uses generic angles, checked against Eigen's AngleAxis products.
const std::vector<std::string> kChainLines = {
    "HIERARCHY",                                                                 // 1
    "ROOT root",                                                                 // 2
    "{",                                                                         // 3
    "\tOFFSET 1 2 3",                                                            // 4
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",  // 5
    "\tJOINT a",                                                                 // 6
    "\t{",                                                                       // 7
    "\t\tOFFSET 0 2 0",                                                          // 8
    "\t\tCHANNELS 3 Xrotation Yrotation Zrotation",                              // 9
    "\t\tJOINT b",                                                               // 10
    "\t\t{",                                                                     // 11
    "\t\t\tOFFSET 3 0 0",                                                        // 12
    "\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation",                            // 13
    "\t\t\tEnd Site",                                                            // 14
    "\t\t\t{",                                                                   // 15
    "\t\t\t\tOFFSET 0 0 4",                                                      // 16
    "\t\t\t}",                                                                   // 17
    "\t\t}",                                                                     // 18
    "\t}",                                                                       // 19
    "}",                                                                         // 20
    "MOTION",                                                                    // 21
    "Frames: 2",                                                                 // 22
    "Frame Time: 0.04",                                                          // 23
    "10 20 30 90 90 0 90 90 0 90 0 90",                                          // 24
    "-1.5 0.25 2 30 -45 17 12.5 -60 33 -75 5 140",                               // 25
};

std::string join(const std::vector<std::string>& lines, const std::string& end = "\n") {
  std::string text;
  for (const std::string& line : lines) text += line + end;
  return text;
}

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d rot(int axis, double degrees) {
  return Eigen::AngleAxisd(degrees * kPi / 180.0, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
}

std::string data_path(const std::string& file) {
  return std::string(TOPOCOORDS_EXAMPLES_DATA_DIR) + "/" + file;
}

bool starts_with(const std::string& text, const std::string& prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

void require_same_clip(const BvhClip& a, const BvhClip& b) {
  REQUIRE(a.joints.size() == b.joints.size());
  for (std::size_t j = 0; j < a.joints.size(); ++j) {
    CAPTURE(j);
    CHECK(a.joints[j].name == b.joints[j].name);
    CHECK(a.joints[j].parent == b.joints[j].parent);
    CHECK(a.joints[j].offset == b.joints[j].offset);
    CHECK(a.joints[j].channels == b.joints[j].channels);
    CHECK(a.joints[j].first_channel == b.joints[j].first_channel);
    CHECK(a.joints[j].is_end_site == b.joints[j].is_end_site);
  }
  REQUIRE(a.frames.rows() == b.frames.rows());
  REQUIRE(a.frames.cols() == b.frames.cols());
  CHECK(a.frames == b.frames);
  CHECK(a.frame_time == b.frame_time);
}

// The joints docs/mocap.md maps to body parts (head top, neck, shoulders, elbows, wrists, hand
// points, hips, knees, ankles, toes).
const char* const kMappedJoints[] = {
    "CC_Base_Head_end",     "CC_Base_Head",       "CC_Base_NeckTwist01", "CC_Base_NeckTwist02",
    "CC_Base_Spine02",      "CC_Base_Spine01",    "CC_Base_Waist",       "CC_Base_L_Clavicle",
    "CC_Base_R_Clavicle",   "CC_Base_L_Upperarm", "CC_Base_R_Upperarm",  "CC_Base_L_Forearm",
    "CC_Base_R_Forearm",    "CC_Base_L_Hand",     "CC_Base_R_Hand",      "CC_Base_L_Hand_end",
    "CC_Base_R_Hand_end",   "CC_Base_Hip",        "CC_Base_Pelvis",      "CC_Base_L_Thigh",
    "CC_Base_R_Thigh",      "CC_Base_L_Calf",     "CC_Base_R_Calf",      "CC_Base_L_Foot",
    "CC_Base_R_Foot",       "CC_Base_L_ToeBase",  "CC_Base_R_ToeBase",   "CC_Base_L_ToeBase_end",
    "CC_Base_R_ToeBase_end"};

BvhClip shipped_clip() {
  const BvhParseResult result = bvh_read_file(data_path("cmu_002_05_excerpt.bvh"));
  INFO(result.error);
  REQUIRE(result.ok);
  return result.clip;
}

}  // namespace

TEST_CASE("bvh: a 3-joint chain read from a file, positions computed by hand (ZXY, XYZ, ZXY)",
          "[bvh]") {
  // Written with CRLF line ends and tabs, read back through bvh_read_file.
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / "topocoords_test_bvh_chain.bvh";
  {
    std::ofstream file(path, std::ios::binary);
    file << join(kChainLines, "\r\n");
  }
  const BvhParseResult result = bvh_read_file(path.string());
  std::filesystem::remove(path);
  INFO(result.error);
  REQUIRE(result.ok);
  const BvhClip& clip = result.clip;
  REQUIRE(clip.num_joints() == 4);
  CHECK(clip.joints[3].name == "b_end");
  CHECK(clip.joints[3].is_end_site);
  CHECK(clip.joints[2].parent == 1);
  CHECK(clip.joints[2].first_channel == 9);
  CHECK(clip.num_channels() == 12);
  CHECK(clip.num_frames() == 2);
  CHECK(clip.frame_time == 0.04);
  CHECK(bvh_find_joint(clip, "a") == 1);
  CHECK(bvh_find_joint(clip, "b_end") == 3);
  CHECK(bvh_find_joint(clip, "nope") == -1);

  // Frame 0. Root: translation (1,2,3) + (10,20,30), R0 = Rz(90) Rx(90): x->y, y->z, z->x.
  // a: offset (0,2,0) -> R0 (0,2,0) = (0,0,2); Ra = Rx(90) Ry(90): x->y, y->z.
  // b: offset (3,0,0) -> R0 Ra (3,0,0) = R0 (0,3,0) = (0,0,3); Rb = Rz(90) Rx(0) Ry(90): z->y.
  // b_end: offset (0,0,4) -> R0 Ra Rb (0,0,4) = R0 Ra (0,4,0) = R0 (0,0,4) = (4,0,0).
  // (The reversed orders would put a at (9,22,33), b at (8,22,35) or b_end at (11,22,42).)
  Eigen::Matrix3Xd expected(3, 4);
  expected << 11, 11, 11, 15,  //
      22, 22, 22, 22,          //
      33, 35, 38, 38;
  const Eigen::Matrix3Xd P0 = bvh_joint_positions(clip, 0);
  REQUIRE(P0.cols() == 4);
  for (Eigen::Index j = 0; j < 4; ++j) {
    CAPTURE(j, P0.col(j).transpose(), expected.col(j).transpose());
    CHECK((P0.col(j) - expected.col(j)).cwiseAbs().maxCoeff() < 1e-12);
  }

  // Frame 1: generic angles, intrinsic products in the listed order.
  const Eigen::Matrix3d R0 = rot(2, 30) * rot(0, -45) * rot(1, 17);
  const Eigen::Matrix3d Ra = rot(0, 12.5) * rot(1, -60) * rot(2, 33);
  const Eigen::Matrix3d Rb = rot(2, -75) * rot(0, 5) * rot(1, 140);
  const Eigen::Vector3d root(1 - 1.5, 2 + 0.25, 3 + 2);
  const Eigen::Vector3d a = root + R0 * Eigen::Vector3d(0, 2, 0);
  const Eigen::Vector3d b = a + R0 * Ra * Eigen::Vector3d(3, 0, 0);
  const Eigen::Vector3d b_end = b + R0 * Ra * Rb * Eigen::Vector3d(0, 0, 4);
  const BvhPose pose = bvh_pose(clip, 1);
  REQUIRE(pose.positions.cols() == 4);
  CHECK((pose.positions.col(0) - root).norm() < 1e-12);
  CHECK((pose.positions.col(1) - a).norm() < 1e-12);
  CHECK((pose.positions.col(2) - b).norm() < 1e-12);
  CHECK((pose.positions.col(3) - b_end).norm() < 1e-12);
  CHECK((pose.rotations[2] - R0 * Ra * Rb).norm() < 1e-12);
  CHECK((pose.rotations[3] - pose.rotations[2]).norm() == 0);

  // Out-of-range frames give an empty pose, not a crash.
  CHECK(bvh_joint_positions(clip, 2).cols() == 0);
  CHECK(bvh_joint_positions(clip, -1).cols() == 0);
  CHECK(std::isnan(bvh_height(clip, 2)));
}

TEST_CASE("bvh: position channels on a joint translate along the parent's axes, in any order",
          "[bvh]") {
  const std::string text =
      "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 2 Zrotation Xposition\n"
      "JOINT j\n{\nOFFSET 1 0 0\nCHANNELS 2 Yrotation Yposition\nEnd Site\n{\nOFFSET 0 0 "
      "1\n}\n}\n}\n"
      "MOTION\nFrames: 1\nFrame Time: 0.5\n90 5 90 2\n";
  const BvhParseResult result = bvh_parse(text);
  INFO(result.error);
  REQUIRE(result.ok);
  // r at (5,0,0), Rr = Rz(90). j: Rr (1, 2, 0) = (-2, 1, 0) -> (3, 1, 0); Rj = Ry(90): z->x.
  // j_end: Rr Rj (0,0,1) = Rr (1,0,0) = (0,1,0) -> (3, 2, 0).
  const Eigen::Matrix3Xd P = bvh_joint_positions(result.clip, 0);
  REQUIRE(P.cols() == 3);
  CHECK((P.col(0) - Eigen::Vector3d(5, 0, 0)).norm() < 1e-12);
  CHECK((P.col(1) - Eigen::Vector3d(3, 1, 0)).norm() < 1e-12);
  CHECK((P.col(2) - Eigen::Vector3d(3, 2, 0)).norm() < 1e-12);
}

TEST_CASE("bvh: write then parse gives the same clip, bit for bit", "[bvh]") {
  const BvhParseResult first = bvh_parse(join(kChainLines));
  REQUIRE(first.ok);
  const std::string written = bvh_write(first.clip);
  REQUIRE_FALSE(written.empty());
  const BvhParseResult second = bvh_parse(written);
  INFO(second.error);
  REQUIRE(second.ok);
  require_same_clip(first.clip, second.clip);
  CHECK(bvh_write(second.clip) == written);

  // Values that need all 17 digits, tiny and large ones, negative zero.
  BvhClip clip = first.clip;
  clip.frames(0, 3) = 0.1 + 0.2;
  clip.frames(1, 4) = -1.0 / 3.0;
  clip.frames(1, 5) = 4.9e-300;
  clip.frames(0, 6) = -0.0;
  clip.joints[1].offset.x() = 1e15 + 0.5;
  clip.frame_time = 1.0 / 120.0;
  const BvhParseResult third = bvh_parse(bvh_write(clip));
  INFO(third.error);
  REQUIRE(third.ok);
  require_same_clip(clip, third.clip);

  // The shipped clip too.
  const BvhClip shipped = shipped_clip();
  const BvhParseResult shipped_again = bvh_parse(bvh_write(shipped));
  REQUIRE(shipped_again.ok);
  require_same_clip(shipped, shipped_again.clip);

  // An inconsistent clip is not written.
  BvhClip broken = first.clip;
  broken.frames.conservativeResize(Eigen::NoChange, 11);
  CHECK_FALSE(bvh_check(broken).empty());
  CHECK(bvh_write(broken).empty());
  CHECK(bvh_joint_positions(broken, 0).cols() == 0);
  broken = first.clip;
  broken.joints[2].parent = 3;
  CHECK_FALSE(bvh_check(broken).empty());
  broken = first.clip;
  broken.joints[1].name = "two words";
  CHECK_FALSE(bvh_check(broken).empty());
  broken = first.clip;
  broken.frame_time = 0;
  CHECK_FALSE(bvh_check(broken).empty());
  CHECK_FALSE(bvh_scale(broken, 2.0));
}

TEST_CASE("bvh: each kind of malformed input is an error naming its line", "[bvh]") {
  struct Case {
    const char* what;
    std::string text;
    std::size_t line;
    const char* message;  // a part of the error
  };
  auto replaced = [](std::size_t line, const std::string& with) {
    std::vector<std::string> lines = kChainLines;
    lines[line - 1] = with;
    return join(lines);
  };
  auto removed = [](std::size_t line) {
    std::vector<std::string> lines = kChainLines;
    lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(line - 1));
    return join(lines);
  };
  auto inserted = [](std::size_t before, const std::string& with) {
    std::vector<std::string> lines = kChainLines;
    lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(before - 1), with);
    return join(lines);
  };
  auto first_lines = [](std::size_t count) {
    return join(std::vector<std::string>(kChainLines.begin(),
                                         kChainLines.begin() + static_cast<std::ptrdiff_t>(count)));
  };
  const std::vector<Case> cases = {
      {"empty text", "", 1, "empty file"},
      {"blank text", " \n\t\r\n", 1, "empty file"},
      {"no HIERARCHY", replaced(1, "HIERARCH"), 1, "expected HIERARCHY"},
      {"unknown keyword", replaced(8, "\t\tOFSET 0 2 0"), 8, "unknown keyword 'OFSET'"},
      {"unknown keyword after a block", inserted(20, "JOINTS x"), 20, "unknown keyword"},
      {"missing '{'", removed(7), 7, "missing '{' after 'a' (line 6)"},
      {"missing '}'", removed(17), 20, "missing '}'"},
      {"extra '}'", inserted(21, "}"), 21, "'}' without an open block"},
      {"'{' with no joint", inserted(4, "{"), 4, "'{' without"},
      {"frame row too short", replaced(25, "1 2 3 4 5 6 7 8 9 10 11"), 25,
       "frame row 1 has 11 values, the hierarchy has 12 channels"},
      {"frame row too long", replaced(24, "1 2 3 4 5 6 7 8 9 10 11 12 13"), 24, "has 13 values"},
      {"non-numeric frame value", replaced(24, "10 20 30 90 abc 0 90 90 0 90 0 90"), 24,
       "value 4: 'abc' is not a finite number"},
      {"NaN frame value", replaced(25, "nan 0 0 0 0 0 0 0 0 0 0 0"), 25, "'nan' is not a finite"},
      {"infinite frame value", replaced(25, "0 0 0 0 0 0 0 0 0 0 0 1e999"), 25, "'1e999'"},
      {"hex frame value", replaced(25, "0x10 0 0 0 0 0 0 0 0 0 0 0"), 25, "'0x10'"},
      {"double sign", replaced(25, "+-1 0 0 0 0 0 0 0 0 0 0 0"), 25, "'+-1'"},
      {"non-numeric OFFSET", replaced(12, "\t\t\tOFFSET 3 x 0"), 12, "OFFSET value 'x'"},
      {"OFFSET with 2 numbers", replaced(12, "\t\t\tOFFSET 3 0"), 12, "OFFSET needs 3 numbers"},
      {"second OFFSET", inserted(9, "OFFSET 0 0 0"), 9, "second OFFSET"},
      {"missing OFFSET", removed(16), 16, "missing OFFSET in 'b_end'"},
      {"fewer frame rows than Frames", replaced(22, "Frames: 3"), 25,
       "'Frames: 3' but the file ends after 2 frame rows"},
      {"more frame rows than Frames", replaced(22, "Frames: 1"), 25,
       "more frame rows than 'Frames: 1'"},
      {"bad Frames count", replaced(22, "Frames: -2"), 22, "expected 'Frames: <count>'"},
      {"bad Frame Time", replaced(23, "Frame Time: fast"), 23, "expected 'Frame Time: <seconds>'"},
      {"zero Frame Time", replaced(23, "Frame Time: 0"), 23, "Frame Time must be positive"},
      {"unknown channel name", replaced(9, "\t\tCHANNELS 3 Xrotation Wrotation Zrotation"), 9,
       "unknown channel name 'Wrotation'"},
      {"lower-case channel name", replaced(9, "\t\tCHANNELS 3 xrotation Yrotation Zrotation"), 9,
       "unknown channel name 'xrotation'"},
      {"CHANNELS count mismatch", replaced(9, "\t\tCHANNELS 4 Xrotation Yrotation Zrotation"), 9,
       "CHANNELS 4 lists 3 channel names"},
      {"CHANNELS count not a number", replaced(9, "\t\tCHANNELS three"), 9, "needs a count"},
      {"CHANNELS in an End Site", inserted(17, "CHANNELS 1 Xrotation"), 17,
       "an End Site has no CHANNELS"},
      {"JOINT before CHANNELS", removed(9), 9, "JOINT before the CHANNELS of 'a'"},
      {"JOINT inside an End Site", inserted(17, "JOINT c"), 17, "inside an End Site"},
      {"duplicate name", replaced(10, "\t\tJOINT a"), 10, "duplicate joint name 'a'"},
      {"name of two words", replaced(10, "\t\tJOINT b c"), 10, "must be one word"},
      {"JOINT without a name", replaced(10, "\t\tJOINT"), 10, "JOINT without a name"},
      {"End without Site", replaced(14, "\t\t\tEnd"), 14, "expected 'End Site'"},
      {"ROOT inside a joint", replaced(10, "\t\tROOT b"), 10, "ROOT inside 'a'"},
      {"empty hierarchy", "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.1\n", 2, "empty hierarchy"},
      {"truncated in the hierarchy", first_lines(12), 12,
       "unexpected end of file: missing '}' of 'b'"},
      {"truncated after a declaration", first_lines(10), 10, "missing '{' after 'b'"},
      {"truncated after the hierarchy", first_lines(20), 20, "missing MOTION"},
      {"truncated after MOTION", first_lines(21), 21, "missing 'Frames: <count>'"},
      {"truncated after Frames", first_lines(22), 22, "missing 'Frame Time: <seconds>'"},
      {"truncated in the frames", first_lines(24), 24, "ends after 1 frame rows"},
      {"text after MOTION", replaced(21, "MOTION now"), 21, "unexpected 'now' after MOTION"},
      {"binary garbage token", replaced(8, std::string("\x01\xff\x00z", 4)), 8,
       "unknown keyword '\\x01\\xff\\x00z'"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.what);
    const BvhParseResult result = bvh_parse(c.text);
    CAPTURE(result.error);
    CHECK_FALSE(result.ok);
    CHECK(result.line == c.line);
    CHECK(starts_with(result.error, "line " + std::to_string(c.line) + ": "));
    CHECK(result.error.find(c.message) != std::string::npos);
    CHECK(result.clip.joints.empty());
    CHECK(result.clip.frames.size() == 0);
  }
  const BvhParseResult missing = bvh_read_file("/nonexistent/dir/clip.bvh");
  CHECK_FALSE(missing.ok);
  CHECK(missing.line == 0);
  CHECK(missing.error.find("cannot open") != std::string::npos);
}

TEST_CASE("bvh: every truncation and seeded random mutations never crash", "[bvh]") {
  const std::string valid = join(kChainLines);
  auto check_result = [](const BvhParseResult& result) {
    if (result.ok) {
      // A successful parse is a consistent clip that writes and reads back the same.
      CHECK(bvh_check(result.clip).empty());
      const BvhParseResult again = bvh_parse(bvh_write(result.clip));
      CHECK(again.ok);
      CHECK(again.clip.frames == result.clip.frames);
      for (Eigen::Index f = 0; f < result.clip.num_frames(); ++f)
        CHECK(bvh_joint_positions(result.clip, f).allFinite());
    } else {
      CHECK(starts_with(result.error, "line "));
      CHECK(result.line >= 1);
    }
  };
  int truncations_ok = 0;
  for (std::size_t n = 0; n < valid.size(); ++n) {
    CAPTURE(n);
    const BvhParseResult result = bvh_parse(valid.substr(0, n));
    truncations_ok += result.ok ? 1 : 0;
    check_result(result);
  }
  // Only cuts inside or right after the last row's last value can leave a valid file.
  CHECK(truncations_ok <= 6);

  std::mt19937 rng(20261216u);
  const std::string bytes = " \t\r\n{}.-+0123456789eEXYZrotationpsiEndSiteJOINTOFFSETCHANNELS:";
  int mutations_ok = 0;
  const int trials = 3000;
  for (int trial = 0; trial < trials; ++trial) {
    std::string text = valid;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits && !text.empty(); ++e) {
      const std::size_t at = rng() % text.size();
      const auto kind = static_cast<unsigned>(rng() % 5);
      const char byte = (kind == 4) ? static_cast<char>(rng() % 256) : bytes[rng() % bytes.size()];
      if (kind == 0 || kind == 4) {
        text[at] = byte;
      } else if (kind == 1) {
        text.insert(text.begin() + static_cast<std::ptrdiff_t>(at), byte);
      } else if (kind == 2) {
        text.erase(at, 1 + rng() % 8);
      } else {
        const std::size_t from = rng() % text.size();
        text.insert(at, text.substr(from, 1 + rng() % 40));
      }
    }
    CAPTURE(trial, text);
    const BvhParseResult result = bvh_parse(text);
    mutations_ok += result.ok ? 1 : 0;
    check_result(result);
  }
  // Most mutations break the file; some (a digit changed in a value) do not.
  CHECK(mutations_ok > 0);
  CHECK(mutations_ok < trials);
}

TEST_CASE("bvh: the shipped excerpt (CMU 02_05, 180 frames at 30 fps) and its skeleton", "[bvh]") {
  BvhClip clip = shipped_clip();
  CHECK(clip.num_frames() == 180);
  CHECK(clip.frame_time == 0.033333);
  CHECK(std::abs(1.0 / clip.frame_time - 30.0) < 1e-3);
  CHECK(clip.num_joints() == 29);  // 24 joints and 5 End Sites
  CHECK(clip.num_channels() == 75);
  CHECK(clip.joints[0].name == "CC_Base_Hip");
  for (const char* name : kMappedJoints) {
    CAPTURE(name);
    CHECK(bvh_find_joint(clip, name) >= 0);
  }

  // Units are centimetres: 182.4 from the lowest toe point to the head top at frame 0.
  const double height_cm = bvh_height(clip, 0);
  CHECK(height_cm > 182.0);
  CHECK(height_cm < 183.0);
  BvhClip metres = clip;
  REQUIRE(bvh_scale(metres, 0.01));
  CHECK(std::abs(bvh_height(metres, 0) - 0.01 * height_cm) < 1e-12);

  REQUIRE(bvh_scale_to_height(clip, 1.70));
  CHECK(std::abs(bvh_height(clip, 0) - 1.70) < 1e-12);
  CHECK_FALSE(bvh_scale_to_height(clip, -1.0));
  CHECK_FALSE(bvh_scale(clip, 0.0));

  // Every frame, scaled to 1.70 m: a standing figure (leaning into punches lowers the head top
  // to 1.56 m); bone lengths equal the offsets; the root stays within 0.12 m of its start
  // horizontally; no point moves more than 0.09 m between frames (1/30 s; the fastest is the
  // punching forearm, 0.078 m).
  double min_height = 1e9, max_height = 0, max_bone_error = 0, max_step = 0, max_root_travel = 0;
  const Eigen::Vector3d root_start = bvh_joint_positions(clip, 0).col(0);
  Eigen::Matrix3Xd previous;
  for (Eigen::Index f = 0; f < clip.num_frames(); ++f) {
    const Eigen::Matrix3Xd P = bvh_joint_positions(clip, f);
    REQUIRE(P.cols() == clip.num_joints());
    const double height = P.row(1).maxCoeff() - P.row(1).minCoeff();
    min_height = std::min(min_height, height);
    max_height = std::max(max_height, height);
    for (int j = 1; j < clip.num_joints(); ++j) {
      const BvhJoint& joint = clip.joints[static_cast<std::size_t>(j)];
      const double bone = (P.col(j) - P.col(joint.parent)).norm();
      max_bone_error = std::max(max_bone_error, std::abs(bone - joint.offset.norm()));
    }
    const Eigen::Vector3d travel = P.col(0) - root_start;
    max_root_travel = std::max(max_root_travel, std::hypot(travel.x(), travel.z()));
    if (f > 0) max_step = std::max(max_step, (P - previous).colwise().norm().maxCoeff());
    previous = P;
  }
  CAPTURE(min_height, max_height, max_bone_error, max_step, max_root_travel);
  CHECK(min_height > 1.55);
  CHECK(max_height < 1.71);
  CHECK(max_bone_error < 1e-9);
  CHECK(max_root_travel < 0.12);
  CHECK(max_step < 0.09);

  // In the library's Z-up frame at frame 0: head top over hips over toes, the left thigh
  // towards +y (left), the left toes ahead of the ankle in +x (forward).
  const Eigen::Matrix3Xd Z = bvh_to_z_up(bvh_joint_positions(clip, 0));
  auto at = [&](const char* name) { return Eigen::Vector3d(Z.col(bvh_find_joint(clip, name))); };
  CHECK(at("CC_Base_Head_end").z() > at("CC_Base_Hip").z() + 0.7);
  CHECK(at("CC_Base_Hip").z() > at("CC_Base_L_ToeBase_end").z() + 0.8);
  CHECK(at("CC_Base_L_Thigh").y() > at("CC_Base_R_Thigh").y() + 0.1);
  CHECK(at("CC_Base_L_ToeBase_end").x() > at("CC_Base_L_Foot").x() + 0.1);
  // The pelvis faces left x up, 21.5 degrees clockwise of +x seen from above (the right foot
  // of the boxing stance points out to the side, so it is not tested).
  const Eigen::Vector3d forward =
      (at("CC_Base_L_Thigh") - at("CC_Base_R_Thigh")).cross(Eigen::Vector3d::UnitZ()).normalized();
  CHECK(forward.x() > 0.9);
  CHECK(forward.y() < -0.3);
  CHECK((bvh_y_up_to_z_up() * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitZ()).norm() == 0);
  CHECK(bvh_y_up_to_z_up().determinant() == 1);
}
