#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mission/mission_log.hpp"
#include "sylva/mission/tree_list.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {
std::string tempPath(const std::string& name) {
  return ::testing::TempDir() + "/sylva_mission_" + name;
}
}  // namespace

TEST(MissionLog, AppendsJsonLinesAndReadsThemBack) {
  const std::string path = tempPath("log.jsonl");
  std::remove(path.c_str());
  {
    MissionLog log(path);
    MissionEvent e;
    e.time_s = 1.5;
    e.tree = "t1";
    e.task = "drive";
    e.event = "failed";
    e.detail = "tracking error \"large\"";
    e.duration_s = 30.0;
    e.values["error_m"] = 1.25;
    log.record(e);
    e.event = kEventTreeGrabbed;
    log.record(e);
  }
  {
    MissionLog log(path);  // a restart appends
    MissionEvent e;
    e.tree = "t2";
    e.task = "mission";
    e.event = kEventTreeSkipped;
    log.record(e);
  }
  const auto events = MissionLog::read(path);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].detail, "tracking error \"large\"");
  EXPECT_EQ(events[0].values.at("error_m"), 1.25);
  EXPECT_EQ(events[0].duration_s, 30.0);
  const MissionProgress p = progressFromEvents(events);
  EXPECT_TRUE(p.finished("t1"));
  EXPECT_TRUE(p.finished("t2"));
  EXPECT_FALSE(p.finished("t3"));
  EXPECT_EQ(p.grabbed.size(), 1u);
}

TEST(MissionLog, TruncatedLastLineIsIgnoredOtherGarbageIsAnError) {
  const std::string path = tempPath("trunc.jsonl");
  writeTextFile(path, "{\"t\":1,\"tree\":\"a\",\"task\":\"x\",\"event\":\"tree_grabbed\"}\n{\"t\":2,\"tree\":\"b\",\"ta");
  const auto events = MissionLog::read(path);
  ASSERT_EQ(events.size(), 1u);
  writeTextFile(path, "{\"t\":1,\"task\":\"x\",\"event\":\"e\"}\nnot json\n{\"t\":1,\"task\":\"x\",\"event\":\"e\"}\n");
  try {
    MissionLog::read(path);
    FAIL() << "garbage accepted";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
    EXPECT_EQ(e.byteOffset(), 31);  // the start of line 2
  }
  writeTextFile(path, "{\"t\":1,\"event\":\"e\"}\n");
  EXPECT_THROW(MissionLog::read(path), IoError);  // no task
  EXPECT_THROW(MissionLog::read(tempPath("does_not_exist")), IoError);
}

TEST(TreeList, CsvAndGeoJsonRoundTrip) {
  std::vector<TargetTree> trees(2);
  trees[0].id = "a";
  trees[0].position_m = {1.5, -2.0};
  trees[0].dbh_m = 0.31;
  trees[1].id = "b";
  trees[1].position_m = {100.25, 7.0};
  trees[1].snag = true;
  for (const char* ext : {".csv", ".geojson"}) {
    const std::string path = tempPath(std::string("trees") + ext);
    saveTreeList(path, trees);
    const auto back = loadTreeList(path);
    ASSERT_EQ(back.size(), 2u) << ext;
    EXPECT_EQ(back[0].id, "a");
    EXPECT_EQ(back[1].position_m, trees[1].position_m);
    EXPECT_DOUBLE_EQ(back[0].dbh_m, 0.31);
    EXPECT_TRUE(std::isnan(back[1].dbh_m)) << ext;
    EXPECT_FALSE(back[0].snag) << ext;
    EXPECT_TRUE(back[1].snag) << ext;
  }
}

TEST(TreeList, ReadsTheDetectorsClassAndRejectsAnUnknownOne) {
  // The header sylva detect writes (perception::writeTreesCsv), a tree and a snag.
  const std::string path = tempPath("classes.csv");
  writeTextFile(path,
                "id,x,y,z,dbh_m,height_m,score,source,grasp_diameter_m,breast_height_x,breast_height_y,stem_top_m,class\n"
                "1,10,20,0.5,0.31,21.0,0.9,stem,0.3,10,20,15.2,tree\n"
                "2,12,24,0.5,0.28,6.1,0.8,stem,0.27,12,24,6.1,Snag\n");
  const auto trees = loadTreeList(path);
  ASSERT_EQ(trees.size(), 2u);
  EXPECT_FALSE(trees[0].snag);
  EXPECT_TRUE(trees[1].snag);
  // Without the column every tree is a tree.
  writeTextFile(path, "x,y\n1,2\n");
  EXPECT_FALSE(loadTreeList(path)[0].snag);
  // Any other value (or none) is an error naming the file, the line and the column.
  for (const char* value : {"dead", ""}) {
    writeTextFile(path, std::string("x,y,class\n1,2,tree\n3,4,") + value + "\n");
    try {
      loadTreeList(path);
      ADD_FAILURE() << "class '" << value << "' was accepted";
    } catch (const IoError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("classes.csv"), std::string::npos) << what;
      EXPECT_NE(what.find("line 3"), std::string::npos) << what;
      EXPECT_NE(what.find("'class'"), std::string::npos) << what;
    }
  }
  const std::string gj = tempPath("classes.geojson");
  const std::string feature = "{\"type\": \"FeatureCollection\", \"features\": [{\"geometry\": {\"type\": \"Point\", "
                              "\"coordinates\": [1, 2]}, \"properties\": {\"class\": ";
  writeTextFile(gj, feature + "\"snag\"}}]}");
  EXPECT_TRUE(loadTreeList(gj)[0].snag);
  for (const char* value : {"\"stump\"", "1"}) {
    writeTextFile(gj, feature + value + "}}]}");
    try {
      loadTreeList(gj);
      ADD_FAILURE() << "class " << value << " was accepted";
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find("feature 0: property 'class'"), std::string::npos) << e.what();
    }
  }
}

TEST(TreeList, AcceptsDetectorCsvAndRejectsBadInput) {
  const std::string path = tempPath("det.csv");
  writeTextFile(path, "x,y,z,dbh,height,score\n1,2,0.5,0.3,20,0.9\n3,4,0.5,0.2,18,0.8\n");
  const auto trees = loadTreeList(path);
  ASSERT_EQ(trees.size(), 2u);
  EXPECT_EQ(trees[1].id, "t1");
  EXPECT_DOUBLE_EQ(trees[1].dbh_m, 0.2);
  writeTextFile(path, "a,b\n1,2\n");
  EXPECT_THROW(loadTreeList(path), IoError);
  writeTextFile(path, "x,y\n1,zz\n");
  try {
    loadTreeList(path);
    FAIL();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  writeTextFile(path, "id,x,y\nq,1,2\nq,3,4\n");
  EXPECT_THROW(loadTreeList(path), IoError);
  const std::string gj = tempPath("bad.geojson");
  writeTextFile(gj, "{\"type\": \"FeatureCollection\", \"features\": [{\"geometry\": {\"type\": \"LineString\"}}]}");
  EXPECT_THROW(loadTreeList(gj), IoError);
  writeTextFile(gj, "{\"type\": \"Feature");
  EXPECT_THROW(loadTreeList(gj), IoError);
  EXPECT_THROW(saveTreeList(tempPath("x.txt"), {}), InvalidArgument);
}

TEST(TreeList, SelectionByDbhAndCorridor) {
  std::vector<TargetTree> inv(4);
  for (int i = 0; i < 4; ++i) {
    inv[static_cast<std::size_t>(i)].id = std::to_string(i);
    inv[static_cast<std::size_t>(i)].position_m = {10.0 * i, i % 2 == 0 ? 1.0 : 8.0};
    inv[static_cast<std::size_t>(i)].dbh_m = 0.1 + 0.1 * i;
  }
  TreeSelectionRule rule;
  rule.min_dbh_m = 0.15;
  rule.corridor = {{0, 0}, {40, 0}};
  rule.corridor_half_width_m = 6.0;
  const auto sel = selectTrees(inv, rule);
  ASSERT_EQ(sel.size(), 1u);
  EXPECT_EQ(sel[0].id, "2");
  rule.corridor.clear();
  rule.max_trees = 2;
  EXPECT_EQ(selectTrees(inv, rule).size(), 2u);
  rule.min_dbh_m = 1.0;
  rule.max_dbh_m = 0.5;
  EXPECT_THROW(selectTrees(inv, rule), InvalidArgument);
}
