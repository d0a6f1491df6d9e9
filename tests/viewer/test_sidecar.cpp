// Tests for examples/common/sidecar.hpp: the JSON text of the frames sidecar (format
// "topocoords-frames-sidecar", version 1; docs/viewer.md): string escapes, numbers that read
// back exactly, NaN / inf as null, inconsistent sizes refused, the file next to the CSV.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include "common/sidecar.hpp"

namespace ex = topocoords_examples;

TEST_CASE("sidecar: the exact text of a small sidecar") {
  ex::SidecarInfo info;
  info.title = "t";
  info.chain_names = {"arm", "ring"};
  info.radii = {0.05, std::numeric_limits<double>::quiet_NaN()};
  info.rigid = {false, true};
  info.frame_time = 0.04;
  ex::WritheSeries s;
  s.name = "arm / ring";
  s.chain_a = 0;
  s.chain_b = 1;
  s.values = {0.0, 0.1, -1e-300, std::numeric_limits<double>::infinity(),
              std::numeric_limits<double>::quiet_NaN()};
  info.writhe.push_back(s);
  CHECK(ex::frames_sidecar_json(info) ==
        "{\n"
        "  \"format\": \"topocoords-frames-sidecar\",\n"
        "  \"version\": 1,\n"
        "  \"title\": \"t\",\n"
        "  \"frame_time\": 0.04,\n"
        "  \"chains\": [\n"
        "    {\"name\": \"arm\", \"radius\": 0.05, \"rigid\": false},\n"
        "    {\"name\": \"ring\", \"radius\": null, \"rigid\": true}\n"
        "  ],\n"
        "  \"writhe\": [\n"
        "    {\"name\": \"arm / ring\", \"chains\": [0, 1], \"values\": [0, 0.1, -1e-300, null, "
        "null]}\n"
        "  ]\n"
        "}\n");
}

TEST_CASE("sidecar: strings are escaped, numbers read back exactly") {
  CHECK(ex::detail_sidecar::json_string("a\"b\\c\nd\te\x01"
                                        "f\x1f") == "\"a\\\"b\\\\c\\nd\\te\\u0001f\\u001f\"");
  CHECK(ex::detail_sidecar::json_string("ring \xc3\xa9") == "\"ring \xc3\xa9\"");  // UTF-8 as is
  for (const double x : {1.0 / 3.0, 0.1 + 0.2, -2.5e-17, 1e308, 5e-324, 123456789.0}) {
    const std::string t = ex::detail_sidecar::json_number(x);
    CAPTURE(x, t);
    CHECK(std::strtod(t.c_str(), nullptr) == x);
  }
  CHECK(ex::detail_sidecar::json_number(-std::numeric_limits<double>::infinity()) == "null");
}

TEST_CASE("sidecar: sizes other than the chain count are refused") {
  ex::SidecarInfo info;
  info.chain_names = {"a", "b"};
  info.radii = {0.1};
  CHECK(ex::frames_sidecar_json(info).empty());
  CHECK_FALSE(ex::write_frames_sidecar("unused.csv", info));
  info.radii.clear();
  info.rigid = {true, false, true};
  CHECK(ex::frames_sidecar_json(info).empty());
  info.rigid.clear();
  const std::string j = ex::frames_sidecar_json(info);  // no radii, no rigid: null / false
  CHECK(j.find("{\"name\": \"b\", \"radius\": null, \"rigid\": false}") != std::string::npos);
  CHECK(j.find("\"writhe\": []") != std::string::npos);
  CHECK(j.find("frame_time") == std::string::npos);
}

TEST_CASE("sidecar: written next to the CSV, writhe series from a Motion") {
  ex::Motion m;
  Eigen::Matrix3Xd a(3, 2), b(3, 2);
  a << 0, 0, 0, 0, -1, 1;  // along z at x = 0
  b << -1, 1, 0.5, 0.5, 0, 0;
  m.add_frame({a, b});
  m.add_frame({a});  // chain 1 missing: NaN, written as null
  const ex::WritheSeries s = ex::writhe_series(m, 0, 1, "a/b");
  REQUIRE(s.values.size() == 2);
  CHECK(s.values[0] == Approx(topocoords::writhe(a, b)));
  CHECK(std::isnan(s.values[1]));
  ex::SidecarInfo info;
  info.chain_names = {"a", "b"};
  info.writhe.push_back(s);
  const std::string csv = "test_sidecar_out.csv";
  REQUIRE(ex::write_frames_sidecar(csv, info));
  std::ifstream in(csv + ".json");
  std::stringstream text;
  text << in.rdbuf();
  CHECK(text.str() == ex::frames_sidecar_json(info));
  CHECK(text.str().find(", null]}") != std::string::npos);
  std::remove((csv + ".json").c_str());
}
