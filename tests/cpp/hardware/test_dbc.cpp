// The DBC reader and codec, checked against frames computed by hand, and heap.dbc.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/hardware/dbc.hpp"
#include "sylva/hardware/heap_protocol.hpp"

using namespace sylva;
using namespace sylva::hardware;

namespace {
const char* kSmallDbc = R"(VERSION "test 1"

NS_ :
	CM_
	BA_DEF_

BS_:

BU_: ECU TOOL

BO_ 100 Mixed: 8 ECU
 SG_ IntelSigned : 0|16@1- (0.0001,0) [-3.2768|3.2767] "rad" TOOL
 SG_ IntelOdd : 20|12@1+ (1,0) [0|4095] "" TOOL,ECU
 SG_ MotoOdd : 44|12@0+ (1,0) [0|4095] "" TOOL
 SG_ Temp : 56|8@1+ (1,-40) [-40|215] "degC" TOOL

BO_ 101 Moto: 8 ECU
 SG_ Word : 7|16@0+ (1,0) [0|65535] "" TOOL
 SG_ Roll : 23|16@0- (0.0001,0) [-3.2768|3.2767] "rad" TOOL
 SG_ State : 32|2@1+ (1,0) [0|3] "" TOOL

BO_ 2147484160 Extended: 4 ECU
 SG_ Value : 0|32@1- (0.5,10) [0|0] "" TOOL

BO_ 200 Muxed: 8 ECU
 SG_ Page M : 0|8@1+ (1,0) [0|1] "" TOOL
 SG_ A m0 : 8|16@1+ (1,0) [0|65535] "" TOOL
 SG_ B m1 : 8|8@1- (2,0) [-256|254] "" TOOL
 SG_ Always : 56|8@1+ (1,0) [0|255] "" TOOL

CM_ "database comment";
CM_ BO_ 100 "a message
spanning two lines";
CM_ SG_ 101 Roll "roll angle";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_DEF_ "GenMsgCycleTime" 100;
BA_ "GenMsgCycleTime" BO_ 101 10;
VAL_ 101 State 0 "Off" 1 "On" 2 "Error" ;
)";

DbcDatabase small() { return DbcDatabase::parse(kSmallDbc, "small.dbc"); }

std::string parseError(const std::string& text) {
  try {
    DbcDatabase::parse(text, "bad.dbc");
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Dbc, ParsesMessagesSignalsAndAttributes) {
  const DbcDatabase db = small();
  EXPECT_EQ(db.version(), "test 1");
  ASSERT_EQ(db.messages().size(), 4u);
  EXPECT_EQ(db.nodes(), (std::vector<std::string>{"ECU", "TOOL"}));
  const DbcMessage* m = db.message(100);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->name, "Mixed");
  EXPECT_EQ(m->transmitter, "ECU");
  EXPECT_EQ(m->comment, "a message\nspanning two lines");
  EXPECT_DOUBLE_EQ(m->cycle_time_s, 0.1);  // BA_DEF_DEF_ default
  const DbcSignal* odd = m->signal("IntelOdd");
  ASSERT_NE(odd, nullptr);
  EXPECT_EQ(odd->receivers, (std::vector<std::string>{"TOOL", "ECU"}));
  const DbcMessage* moto = db.messageByName("Moto");
  ASSERT_NE(moto, nullptr);
  EXPECT_DOUBLE_EQ(moto->cycle_time_s, 0.01);
  EXPECT_EQ(moto->signal("Roll")->comment, "roll angle");
  EXPECT_EQ(moto->signal("Roll")->byte_order, ByteOrder::BigEndian);
  EXPECT_TRUE(moto->signal("Roll")->is_signed);
  EXPECT_EQ(moto->signal("State")->values.at(2), "Error");
  const DbcMessage* ext = db.message(0x200, true);
  ASSERT_NE(ext, nullptr);
  EXPECT_EQ(ext->length, 4);
  EXPECT_EQ(db.message(0x200, false), nullptr);
  EXPECT_EQ(db.messageByName("Muxed")->multiplexor()->name, "Page");
}

TEST(Dbc, IntelSignalsMatchHandComputedBytes) {
  const DbcDatabase db = small();
  // IntelSigned -1.2345 -> raw -12345 = 0xCFC7 -> C7 CF. IntelOdd 0xABC at bits 20..31:
  // byte 2 high nibble = C, byte 3 = AB. Temp 25 degC -> raw 65 = 0x41.
  // MotoOdd 0x5A5 = 0101 1010 0101 at start bit 44 (@0): byte 5 bits 4..0 = 01011 (0x0B),
  // byte 6 bits 7..1 = 0100101 (0x4A).
  const CanFrame f = db.encode("Mixed", {{"IntelSigned", -1.2345}, {"IntelOdd", 0xABC}, {"MotoOdd", 0x5A5}, {"Temp", 25}});
  const std::array<std::uint8_t, 8> expected{0xC7, 0xCF, 0xC0, 0xAB, 0x00, 0x0B, 0x4A, 0x41};
  for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expected[i]) << "byte " << i;
  const DecodedMessage d = db.decode(f);
  EXPECT_NEAR(d.find("IntelSigned")->value, -1.2345, 1e-12);
  EXPECT_EQ(d.find("IntelSigned")->raw, -12345);
  EXPECT_DOUBLE_EQ(d.find("IntelOdd")->value, 0xABC);
  EXPECT_DOUBLE_EQ(d.find("MotoOdd")->value, 0x5A5);
  EXPECT_DOUBLE_EQ(d.find("Temp")->value, 25.0);
  EXPECT_EQ(d.find("Temp")->unit, "degC");
}

TEST(Dbc, MotorolaSignalsSpanBytesMsbFirst) {
  const DbcDatabase db = small();
  // Word 0x1234 at start bit 7 (@0): byte 0 = 12, byte 1 = 34. Roll -0.5 -> raw -5000 =
  // 0xEC78: byte 2 = EC, byte 3 = 78. State 2 in bits 32..33 of byte 4.
  const CanFrame f = db.encode("Moto", {{"Word", 0x1234}, {"Roll", -0.5}, {"State", 2}});
  const std::array<std::uint8_t, 8> expected{0x12, 0x34, 0xEC, 0x78, 0x02, 0, 0, 0};
  for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expected[i]) << "byte " << i;
  const DecodedMessage d = db.decode(f);
  EXPECT_NEAR(d.find("Roll")->value, -0.5, 1e-12);
  EXPECT_EQ(d.find("State")->label, "Error");
  // Decoding frames built by hand.
  CanFrame g = makeCanFrame(101, {0xFF, 0xFE, 0x7F, 0xFF, 0x01, 0, 0, 0});
  const DecodedMessage e = db.decode(g);
  EXPECT_DOUBLE_EQ(e.find("Word")->value, 0xFFFE);
  EXPECT_NEAR(e.find("Roll")->value, 3.2767, 1e-12);
  EXPECT_EQ(e.find("State")->label, "On");
}

TEST(Dbc, MotorolaTwelveBitsAcrossABoundary) {
  DbcSignal s;
  s.start_bit = 12;
  s.length = 12;
  s.byte_order = ByteOrder::BigEndian;
  std::uint8_t d[8] = {};
  // 0xABC = 1010 1011 1100: byte 1 bits 4..0 = 10101 (0x15), byte 2 bits 7..1 = 0111100 (0x78).
  s.insertRaw(d, 8, 0xABC);
  EXPECT_EQ(d[1], 0x15);
  EXPECT_EQ(d[2], 0x78);
  EXPECT_EQ(s.extractRaw(d, 8), 0xABCu);
  EXPECT_TRUE(s.fits(3));
  EXPECT_FALSE(s.fits(2));
}

TEST(Dbc, ExtendedIdsScaleOffsetAndSaturation) {
  const DbcDatabase db = small();
  const CanFrame f = db.encode("Extended", {{"Value", -4.5}});  // (-4.5 - 10) / 0.5 = -29
  EXPECT_TRUE(f.extended);
  EXPECT_EQ(f.id, 0x200u);
  EXPECT_EQ(f.length, 4);
  EXPECT_EQ(f.data[0], 0xE3);
  EXPECT_EQ(f.data[3], 0xFF);
  EXPECT_DOUBLE_EQ(db.decode(f).find("Value")->value, -4.5);
  EXPECT_THROW(db.encode("Mixed", {{"Temp", 300}}), InvalidArgument);  // above 215
  const DbcSignal* temp = db.message(100)->signal("Temp");
  CanFrame g = makeCanFrame(100, {0, 0, 0, 0, 0, 0, 0, 0});
  EXPECT_FALSE(temp->encode(g, 1000.0));
  EXPECT_EQ(g.data[7], 0xFF);  // saturated
  EXPECT_DOUBLE_EQ(temp->rawMinimumPhysical(), -40.0);
  EXPECT_DOUBLE_EQ(temp->rawMaximumPhysical(), 215.0);
}

TEST(Dbc, MultiplexedSignalsFollowTheSelector) {
  const DbcDatabase db = small();
  const CanFrame f0 = db.encode("Muxed", {{"Page", 0}, {"A", 0xBEEF}, {"Always", 7}});
  EXPECT_EQ(f0.data[1], 0xEF);
  EXPECT_EQ(f0.data[2], 0xBE);
  const DecodedMessage d0 = db.decode(f0);
  EXPECT_NE(d0.find("A"), nullptr);
  EXPECT_EQ(d0.find("B"), nullptr);
  const CanFrame f1 = db.encode("Muxed", {{"Page", 1}, {"B", -6}});
  EXPECT_EQ(f1.data[0], 1);
  EXPECT_EQ(f1.data[1], 0xFD);  // -3 raw
  const DecodedMessage d1 = db.decode(f1);
  EXPECT_EQ(d1.find("A"), nullptr);
  EXPECT_DOUBLE_EQ(d1.find("B")->value, -6.0);
  EXPECT_THROW(db.encode("Muxed", {{"Page", 1}, {"A", 1}}), InvalidArgument);
  EXPECT_THROW(db.encode("Muxed", {{"Nope", 1}}), InvalidArgument);
  EXPECT_THROW(db.encode("NoSuchMessage", {}), InvalidArgument);
  EXPECT_THROW(db.decode(makeCanFrame(0x7FF, {})), InvalidArgument);
  EXPECT_THROW(db.decode(makeCanFrame(100, {1, 2})), InvalidArgument);  // too short
}

TEST(Dbc, ErrorsNameTheLine) {
  EXPECT_NE(parseError("VERSION \"\"\nFOO_ bar\n").find("bad.dbc:2: unknown keyword 'FOO_'"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\n SG_ S : 0|8@2+ (1,0) [0|1] \"\" X\n").find(":2:"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\n SG_ S : 60|8@1+ (1,0) [0|1] \"\" X\n").find("does not fit"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\n SG_ S : 0|8@1+ (1,0 [0|1] \"\" X\n").find(":2: expected ')'"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 9 E\n").find(":1:"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\nBO_ 1 N: 8 E\n").find(":2: duplicate message id"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\n SG_ S : 0|8@1+ (1,0) [0|1] \"\" X\n\nVAL_ 1 T 0 \"a\" ;\n").find(":4: message M has no signal 'T'"),
            std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\n SG_ S m1 : 0|8@1+ (1,0) [0|1] \"\" X\n").find("no multiplexor"), std::string::npos);
  EXPECT_NE(parseError("CM_ BO_ 5 \"x\";\n").find(":1: unknown message id 5"), std::string::npos);
  EXPECT_NE(parseError("\n\nSIG_VALTYPE_ 1 S : 1;\n").find(":3: SIG_VALTYPE_"), std::string::npos);
  EXPECT_NE(parseError("CM_ \"unterminated\n").find("unterminated string"), std::string::npos);
  EXPECT_NE(parseError("BO_ 1 M: 8 E\n SG_ S : 0|8@1+ (1,0) [0|1] \"\" X Y\n").find(":2: unexpected 'Y'"), std::string::npos);
}

TEST(Dbc, LoadErrorsAreIoErrorsWithOffset) {
  const std::string path = ::testing::TempDir() + "sylva_bad.dbc";
  const std::string text = "VERSION \"\"\n\nBO_ 1 M: 8 E\n SG_ S : 0|8@1+ (1,0) [0|1] \"\" X\nWHAT\n";
  {
    std::ofstream o(path);
    o << text;
  }
  try {
    DbcDatabase::load(path);
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), static_cast<std::int64_t>(text.find("WHAT")));
    EXPECT_NE(std::string(e.what()).find("line 5"), std::string::npos) << e.what();
  }
  EXPECT_THROW(DbcDatabase::load(path + ".missing"), IoError);
}

TEST(HeapProtocol, Crc8SaeJ1850CheckValue) {
  const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc8SaeJ1850(check, 9), 0x4B);  // the catalogued check value of CRC-8/SAE-J1850
}

TEST(HeapProtocol, HeapDbcDefinesTheProtocol) {
  const DbcDatabase db = loadHeapDbc();
  EXPECT_GE(db.messages().size(), 25u);
  for (const DbcMessage& m : db.messages()) {
    EXPECT_NE(m.signal("Counter"), nullptr) << m.name;
    EXPECT_NE(m.signal("Checksum"), nullptr) << m.name;
    EXPECT_GT(m.cycle_time_s, 0.0) << m.name;
    EXPECT_LE(m.cycle_time_s, m.name.find("Diagnostics") != std::string::npos ? 1.0 : 0.05) << m.name;
    EXPECT_FALSE(m.comment.empty()) << m.name;
  }
  for (const char* name : {"LegKinematicsLF", "LegHydraulicsRR", "CabinState", "ArmPosition", "ImuAttitude", "ChassisState",
                           "MachineStatus", "ControllerHeartbeat", "SteeringCommand", "DriveCommand", "LegForceCommand",
                           "ArmCommand", "GripperCommand", "SylvaHeartbeat"})
    EXPECT_NE(db.messageByName(name), nullptr) << name;
  EXPECT_EQ(db.messageByName("MachineStatus")->signal("Mode")->values.at(1), "Autonomous");
}

// The library carries heap.dbc itself (an installed SDK has no source tree): the text is
// the file's, and loadHeapDbc reads $SYLVA_HEAP_DBC instead only when it is set.
TEST(HeapProtocol, CompiledInDbcIsTheConfigFile) {
  std::ifstream in(std::string(SYLVA_SOURCE_DIR) + "/config/can/heap.dbc");
  std::stringstream file;
  file << in.rdbuf();
  EXPECT_EQ(file.str(), heapDbcText());
  ASSERT_EQ(unsetenv("SYLVA_HEAP_DBC"), 0);
  EXPECT_EQ(loadHeapDbc().messages().size(), DbcDatabase::parse(file.str()).messages().size());
  ASSERT_EQ(setenv("SYLVA_HEAP_DBC", "/nonexistent/heap.dbc", 1), 0);
  EXPECT_THROW(loadHeapDbc(), IoError);
  ASSERT_EQ(unsetenv("SYLVA_HEAP_DBC"), 0);
}

TEST(HeapProtocol, DriveCommandMatchesHandComputedFrame) {
  const DbcDatabase db = loadHeapDbc();
  const DbcMessage& m = db.requireMessage("DriveCommand");
  CanFrame f = db.encode("DriveCommand", {{"WheelSpeed", 0.5}, {"CabinYawRate", -0.1}, {"Gripper", 2}, {"HoldLegs", 0},
                                          {"ModeRequest", 1}});
  ASSERT_TRUE(sealHeapFrame(m, f, 3));
  // 0.5 m/s -> 500 = 01F4; -0.1 rad/s -> -1000 = FC18; byte 4 = ModeRequest 1 << 4 | Gripper 2;
  // counter 3 in byte 6; CRC-8/SAE-J1850 over 01 02 F4 01 18 FC 12 00 03 = 0x98.
  const std::array<std::uint8_t, 8> expected{0xF4, 0x01, 0x18, 0xFC, 0x12, 0x00, 0x03, 0x98};
  for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expected[i]) << "byte " << i;
  EXPECT_TRUE(checkHeapFrame(m, f));
  f.data[0] ^= 0x01;
  EXPECT_FALSE(checkHeapFrame(m, f));
  const DecodedMessage d = db.decode(f);
  EXPECT_EQ(d.find("Gripper")->label, "Close");
  EXPECT_EQ(d.find("ModeRequest")->label, "Autonomous");
}
