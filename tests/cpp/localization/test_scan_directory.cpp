// Scans directory: write/read round trip of a simulated sequence, pose CSV errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "sylva/core/error.hpp"
#include "sylva/localization/scan_directory.hpp"
#include "sylva/sim/scan_sequence.hpp"

using namespace sylva;
using namespace sylva::localization;
namespace fs = std::filesystem;

namespace {
fs::path scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("sylva_scandir_" + name + "_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  fs::remove_all(p);
  return p;
}
void writeText(const fs::path& p, const std::string& text) {
  std::ofstream out(p);
  out << text;
}
}  // namespace

TEST(ScanDirectory, RoundTripOfASimulatedSequence) {
  sim::ForestConfig wc;
  wc.size_x_m = wc.size_y_m = 16.0;
  wc.density_trees_per_m2 = 0.05;
  wc.applyClutterLevel("none");
  const sim::ForestWorld world = sim::ForestWorld::generate(wc);
  sim::ScanSequenceConfig sc;
  sc.walk.lidar.beams = 8;
  sc.walk.lidar.horizontal_samples = 128;
  sc.scan_spacing_m = 2.0;
  sc.max_length_m = 4.0;
  const sim::ScanSequence seq = sim::simulateScanSequence(world, sc);
  const fs::path dir = scratch("roundtrip");
  writeScanDirectory(dir.string(), seq.scans, seq.time_s, seq.ground_truth, seq.odometry,
                     GyroStream(seq.gyro_time_s, seq.gyro_rate_radps));
  const ScanDirectory d = ScanDirectory::open(dir.string());
  ASSERT_EQ(d.size(), seq.scans.size());
  ASSERT_TRUE(d.hasTrajectory());
  ASSERT_TRUE(d.hasOdometry());
  EXPECT_EQ(fs::path(d.scanPath(1)).filename().string(), "scan_000001.las");
  for (std::size_t i = 0; i < d.size(); ++i) {
    EXPECT_EQ(d.indices()[i], i);
    const PointCloud c = d.readScan(i);
    ASSERT_EQ(c.size(), seq.scans[i].size());
    ASSERT_TRUE(c.hasTimestamp());
    EXPECT_LT((c.xyz() - seq.scans[i].xyz()).cwiseAbs().maxCoeff(), 0.0006);  // 1 mm LAS quantum
    EXPECT_EQ(c.timestamp[5], seq.scans[i].timestamp[5]);                  // gps_time is a double
    StampedPose t, o;
    ASSERT_TRUE(d.trajectoryPose(i, t));
    ASSERT_TRUE(d.odometryPose(i, o));
    EXPECT_EQ(t.time_s, seq.time_s[i]);
    EXPECT_EQ((t.pose.translation - seq.ground_truth[i].translation).norm(), 0.0);  // %.17g round trip
    EXPECT_LT((o.pose.translation - seq.odometry[i].translation).norm(), 1e-12);
  }
  StampedPose none;
  EXPECT_FALSE(d.trajectoryPose(99, none));
  EXPECT_THROW(d.readScan(d.size()), InvalidArgument);
  // The gyro stream round-trips exactly and is named by its file.
  ASSERT_TRUE(d.hasGyro());
  EXPECT_EQ(d.gyro().times(), seq.gyro_time_s);
  EXPECT_EQ(d.gyro().rates(), seq.gyro_rate_radps);
  EXPECT_NE(d.gyro().name().find("gyro.csv"), std::string::npos);
  // Rewriting with fewer scans and no poses leaves exactly the new content.
  writeScanDirectory(dir.string(), {seq.scans[0]}, {seq.time_s[0]}, {}, {});
  const ScanDirectory d2 = ScanDirectory::open(dir.string());
  EXPECT_EQ(d2.size(), 1u);
  EXPECT_FALSE(d2.hasTrajectory());
  EXPECT_FALSE(d2.hasOdometry());
  EXPECT_FALSE(d2.hasGyro());
  fs::remove_all(dir);
}

TEST(ScanDirectory, BadDirectoriesAndCsvs) {
  EXPECT_THROW(ScanDirectory::open("/nonexistent/sylva/scans"), IoError);
  const fs::path dir = scratch("bad");
  fs::create_directories(dir);
  EXPECT_THROW(ScanDirectory::open(dir.string()), IoError);  // no scans
  // One valid scan.
  PointCloud c(PointMatrix::Random(20, 3));
  c.timestamp.assign(20, 1.0);
  writeScanDirectory(dir.string(), {c}, {1.0}, {}, {});
  const std::string header = "index,time_s,x,y,z,qx,qy,qz,qw\n";
  writeText(dir / "trajectory.csv", header + "0,1.0,0,0,0,0,0,0,1\n");
  EXPECT_NO_THROW(ScanDirectory::open(dir.string()));
  writeText(dir / "trajectory.csv", header + "3,1.0,0,0,0,0,0,0,1\n");  // no scan 3
  EXPECT_THROW(ScanDirectory::open(dir.string()), IoError);
  writeText(dir / "trajectory.csv", header + "0,1.0,0,0,0,0,0,0\n");  // 8 columns
  try {
    ScanDirectory::open(dir.string());
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("trajectory.csv"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos);
  }
  writeText(dir / "trajectory.csv", header + "0,1.0,nan,0,0,0,0,0,1\n");
  EXPECT_THROW(readPoseCsv((dir / "trajectory.csv").string()), IoError);
  writeText(dir / "trajectory.csv", header + "0,1.0,0,0,0,0,0,0,0\n");  // zero quaternion
  EXPECT_THROW(readPoseCsv((dir / "trajectory.csv").string()), IoError);
  writeText(dir / "trajectory.csv", header + "0,1,0,0,0,0,0,0,1\n0,2,0,0,0,0,0,0,1\n");  // duplicate
  EXPECT_THROW(readPoseCsv((dir / "trajectory.csv").string()), IoError);
  writeText(dir / "trajectory.csv", "a,b,c\n");
  EXPECT_THROW(readPoseCsv((dir / "trajectory.csv").string()), IoError);
  fs::remove(dir / "trajectory.csv");
  // gyro.csv: a malformed row and a bad stream name the file and the line.
  const std::string gyro_header = "time_s,wx,wy,wz\n";
  writeText(dir / "gyro.csv", gyro_header + "0.00,0,0,0\n0.01,0,0,0\n");
  EXPECT_TRUE(ScanDirectory::open(dir.string()).hasGyro());
  const auto expectGyroError = [&](const std::string& body, const std::string& what) {
    writeText(dir / "gyro.csv", gyro_header + body);
    try {
      ScanDirectory::open(dir.string());
      ADD_FAILURE() << "accepted: " << body;
    } catch (const IoError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("gyro.csv"), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  expectGyroError("0.00,0,0,0\n0.01,0,0\n", "line 3: expected 4 columns");
  expectGyroError("0.00,0,0,0\n0.01,0,inf,0\n", "line 3: column 3");
  expectGyroError("0.00,0,0,0\n0.01,0,0,0\n0.01,0,0,0\n", "line 4: ");
  expectGyroError("0.00,0,0,0\n0.01,0,0,0\n0.02,0,0,90\n", "rad/s");
  expectGyroError("0.00,0,0,0\n2.00,0,0,0\n", "gap");
  expectGyroError("0.00,0,0,0\n", "at least 2 samples");
  writeText(dir / "gyro.csv", "t,x,y,z\n");
  EXPECT_THROW(readGyroCsv((dir / "gyro.csv").string()), IoError);
  // The line is that of the stream's bad sample, also when the path itself holds "sample N".
  fs::create_directories(dir / "sample 0");
  writeText(dir / "sample 0" / "gyro.csv", gyro_header + "0.00,0,0,0\n0.01,0,0,0\n0.01,0,0,0\n");
  try {
    readGyroCsv((dir / "sample 0" / "gyro.csv").string());
    ADD_FAILURE() << "a repeated time was accepted";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("line 4: "), std::string::npos) << e.what();
  }
  fs::remove_all(dir / "sample 0");
  fs::remove(dir / "gyro.csv");
  // Scans without timestamps cannot be written.
  PointCloud no_time(PointMatrix::Random(5, 3));
  EXPECT_THROW(writeScanDirectory(dir.string(), {no_time}, {0.0}, {}, {}), InvalidArgument);
  EXPECT_THROW(writeScanDirectory(dir.string(), {c}, {}, {}, {}), InvalidArgument);
  fs::remove_all(dir);
}
