#include "sylva/hardware/dbc.hpp"

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva::hardware {

// ---------------------------------------------------------------- codec

namespace {
inline bool getBit(const std::uint8_t* d, std::uint32_t bit) noexcept { return (d[bit / 8] >> (bit % 8)) & 1u; }
inline void setBit(std::uint8_t* d, std::uint32_t bit, bool v) noexcept {
  const auto mask = static_cast<std::uint8_t>(1u << (bit % 8));
  d[bit / 8] = static_cast<std::uint8_t>(v ? (d[bit / 8] | mask) : (d[bit / 8] & ~mask));
}
// Next bit of a Motorola signal walking from its MSB toward its LSB.
inline std::uint32_t motorolaNext(std::uint32_t pos) noexcept { return (pos % 8 == 0) ? pos + 15 : pos - 1; }
}  // namespace

bool DbcSignal::fits(std::size_t length_bytes) const noexcept {
  if (length < 1 || length > 64) return false;
  const std::size_t bits = length_bytes * 8;
  if (byte_order == ByteOrder::LittleEndian) return start_bit + length <= bits;
  std::uint32_t pos = start_bit;
  for (std::uint32_t i = 0; i + 1 < length; ++i) pos = motorolaNext(pos);
  return start_bit < bits && pos < bits;
}

std::uint64_t DbcSignal::extractRaw(const std::uint8_t* data, std::size_t len) const noexcept {
  if (!fits(len)) return 0;
  std::uint64_t raw = 0;
  if (byte_order == ByteOrder::LittleEndian) {
    for (std::uint32_t i = 0; i < length; ++i)
      raw |= static_cast<std::uint64_t>(getBit(data, start_bit + i)) << i;
  } else {
    std::uint32_t pos = start_bit;
    for (std::uint32_t i = 0; i < length; ++i, pos = motorolaNext(pos))
      raw = (raw << 1) | static_cast<std::uint64_t>(getBit(data, pos));
  }
  return raw;
}

void DbcSignal::insertRaw(std::uint8_t* data, std::size_t len, std::uint64_t raw) const noexcept {
  if (!fits(len)) return;
  if (byte_order == ByteOrder::LittleEndian) {
    for (std::uint32_t i = 0; i < length; ++i) setBit(data, start_bit + i, (raw >> i) & 1u);
  } else {
    std::uint32_t pos = start_bit;
    for (std::uint32_t i = 0; i < length; ++i, pos = motorolaNext(pos))
      setBit(data, pos, (raw >> (length - 1 - i)) & 1u);
  }
}

std::int64_t DbcSignal::rawValue(const std::uint8_t* data, std::size_t len) const noexcept {
  const std::uint64_t raw = extractRaw(data, len);
  if (!is_signed || length == 64) return static_cast<std::int64_t>(raw);
  const std::uint64_t sign = 1ull << (length - 1);
  if (raw & sign) return static_cast<std::int64_t>(raw | ~((sign << 1) - 1));  // sign-extend
  return static_cast<std::int64_t>(raw);
}

double DbcSignal::decode(const std::uint8_t* data, std::size_t len) const noexcept {
  const std::int64_t v = rawValue(data, len);
  const double raw = (!is_signed && length == 64) ? static_cast<double>(static_cast<std::uint64_t>(v))
                                                  : static_cast<double>(v);
  return raw * factor + offset;
}

double DbcSignal::rawMinimumPhysical() const noexcept {
  const double lo = is_signed ? -std::ldexp(1.0, static_cast<int>(length) - 1) : 0.0;
  const double hi = is_signed ? std::ldexp(1.0, static_cast<int>(length) - 1) - 1 : std::ldexp(1.0, static_cast<int>(length)) - 1;
  return factor >= 0 ? lo * factor + offset : hi * factor + offset;
}

double DbcSignal::rawMaximumPhysical() const noexcept {
  const double lo = is_signed ? -std::ldexp(1.0, static_cast<int>(length) - 1) : 0.0;
  const double hi = is_signed ? std::ldexp(1.0, static_cast<int>(length) - 1) - 1 : std::ldexp(1.0, static_cast<int>(length)) - 1;
  return factor >= 0 ? hi * factor + offset : lo * factor + offset;
}

bool DbcSignal::encode(std::uint8_t* data, std::size_t len, double physical) const noexcept {
  if (!fits(len) || factor == 0.0) return false;
  bool ok = true;
  double raw = std::isnan(physical) ? 0.0 : std::nearbyint((physical - offset) / factor);
  if (std::isnan(physical)) ok = false;
  const double lo = is_signed ? -std::ldexp(1.0, static_cast<int>(length) - 1) : 0.0;
  const double hi = is_signed ? std::ldexp(1.0, static_cast<int>(length) - 1) - 1 : std::ldexp(1.0, static_cast<int>(length)) - 1;
  if (raw < lo) raw = lo, ok = false;
  if (raw > hi) raw = hi, ok = false;
  std::uint64_t bits;
  if (is_signed) {
    // Largest value for 64-bit fields is 2^63 - 1, which is not representable as double; clamp.
    const double r = raw >= 9.2233720368547748e18 ? 9.2233720368547748e18 - 1024.0 : raw;
    bits = static_cast<std::uint64_t>(static_cast<std::int64_t>(r));
  } else {
    bits = raw >= 1.8446744073709552e19 ? ~0ull : static_cast<std::uint64_t>(raw);
  }
  if (length < 64) bits &= (1ull << length) - 1;
  insertRaw(data, len, bits);
  return ok;
}

const DbcSignal* DbcMessage::signal(const std::string& n) const noexcept {
  for (const auto& s : signals)
    if (s.name == n) return &s;
  return nullptr;
}

const DbcSignal* DbcMessage::multiplexor() const noexcept {
  for (const auto& s : signals)
    if (s.mux == MuxRole::Multiplexor) return &s;
  return nullptr;
}

const DecodedSignal* DecodedMessage::find(const std::string& n) const noexcept {
  for (const auto& s : signals)
    if (s.name == n) return &s;
  return nullptr;
}

// ---------------------------------------------------------------- parser

namespace {

struct ParseError {
  std::size_t line;
  std::size_t offset;
  std::string what;
};

enum class Tok { Ident, Number, String, Punct, End };
struct Token {
  Tok kind = Tok::End;
  std::string text;
  std::size_t line = 0;
  std::size_t offset = 0;
};

std::vector<Token> tokenize(const std::string& s) {
  std::vector<Token> out;
  std::size_t i = 0, line = 1;
  while (i < s.size()) {
    const char c = s[i];
    if (c == '\n') { ++line; ++i; continue; }
    if (std::isspace(static_cast<unsigned char>(c))) { ++i; continue; }
    if (c == '/' && i + 1 < s.size() && s[i + 1] == '/') {  // not DBC, but common in hand-edited files
      while (i < s.size() && s[i] != '\n') ++i;
      continue;
    }
    Token t;
    t.line = line;
    t.offset = i;
    if (c == '"') {
      t.kind = Tok::String;
      ++i;
      while (i < s.size() && s[i] != '"') {
        if (s[i] == '\\' && i + 1 < s.size()) ++i;
        if (s[i] == '\n') ++line;
        t.text += s[i++];
      }
      if (i >= s.size()) throw ParseError{t.line, t.offset, "unterminated string"};
      ++i;
    } else if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      t.kind = Tok::Ident;
      while (i < s.size() && (std::isalnum(static_cast<unsigned char>(s[i])) || s[i] == '_')) t.text += s[i++];
    } else if (std::isdigit(static_cast<unsigned char>(c)) ||
               ((c == '-' || c == '+' || c == '.') && i + 1 < s.size() &&
                (std::isdigit(static_cast<unsigned char>(s[i + 1])) || s[i + 1] == '.'))) {
      t.kind = Tok::Number;
      t.text += s[i++];
      while (i < s.size()) {
        const char d = s[i];
        if (std::isdigit(static_cast<unsigned char>(d)) || d == '.') { t.text += d; ++i; continue; }
        if ((d == 'e' || d == 'E') && i + 1 < s.size() &&
            (std::isdigit(static_cast<unsigned char>(s[i + 1])) || s[i + 1] == '-' || s[i + 1] == '+')) {
          t.text += d; ++i; t.text += s[i++]; continue;
        }
        if ((d == 'x' || d == 'X') && t.text == "0") { t.text += d; ++i; continue; }
        if (std::isxdigit(static_cast<unsigned char>(d)) && t.text.size() > 1 && (t.text[1] == 'x' || t.text[1] == 'X')) {
          t.text += d; ++i; continue;
        }
        break;
      }
    } else {
      t.kind = Tok::Punct;
      t.text = std::string(1, c);
      ++i;
    }
    out.push_back(std::move(t));
  }
  Token end;
  end.line = line;
  end.offset = s.size();
  out.push_back(end);
  return out;
}

class Parser {
 public:
  explicit Parser(const std::string& text) : toks_(tokenize(text)) {}

  void run(std::vector<DbcMessage>& messages, std::vector<std::string>& nodes, std::string& version) {
    msgs_ = &messages;
    while (peek().kind != Tok::End) {
      const Token& t = peek();
      if (t.kind != Tok::Ident) fail(t, "expected a keyword, found '" + t.text + "'");
      const std::string kw = t.text;
      if (kw == "VERSION") { next(); version = expect(Tok::String, "version string").text; }
      else if (kw == "NS_") parseNs();
      else if (kw == "BS_") { const std::size_t l = next().line; expectPunct(":"); skipLine(l); }
      else if (kw == "BU_") parseBu(nodes);
      else if (kw == "BO_") parseBo();
      else if (kw == "SG_") fail(t, "SG_ outside a BO_ message");
      else if (kw == "CM_") parseCm();
      else if (kw == "BA_DEF_") parseBaDef();
      else if (kw == "BA_DEF_DEF_") parseBaDefDef();
      else if (kw == "BA_") parseBa();
      else if (kw == "VAL_") parseVal();
      else if (kw == "VAL_TABLE_") parseValTable();
      else if (kw == "BO_TX_BU_" || kw == "SIG_GROUP_" || kw == "EV_" || kw == "ENVVAR_DATA_" || kw == "BA_DEF_REL_" ||
               kw == "BA_REL_" || kw == "BA_DEF_DEF_REL_" || kw == "BU_SG_REL_" || kw == "BU_EV_REL_" ||
               kw == "BU_BO_REL_" || kw == "SGTYPE_VAL_" || kw == "SIG_TYPE_REF_") skipStatement();
      else if (kw == "SIG_VALTYPE_") fail(t, "SIG_VALTYPE_ (IEEE float signals) is not supported");
      else if (kw == "SG_MUL_VAL_") fail(t, "SG_MUL_VAL_ (extended multiplexing) is not supported");
      else fail(t, "unknown keyword '" + kw + "'");
    }
    finish();
  }

 private:
  [[noreturn]] void fail(const Token& t, const std::string& what) { throw ParseError{t.line, t.offset, what}; }
  const Token& peek(std::size_t k = 0) const { return toks_[std::min(pos_ + k, toks_.size() - 1)]; }
  const Token& next() {
    const Token& t = toks_[pos_];
    if (pos_ + 1 < toks_.size()) ++pos_;
    return t;
  }
  const Token& expect(Tok kind, const char* what) {
    const Token& t = peek();
    if (t.kind != kind) fail(t, std::string("expected ") + what + (t.kind == Tok::End ? ", found end of file" : ", found '" + t.text + "'"));
    return next();
  }
  void expectPunct(const char* p) {
    const Token& t = peek();
    if (t.kind != Tok::Punct || t.text != p) fail(t, std::string("expected '") + p + "'" + (t.kind == Tok::End ? ", found end of file" : ", found '" + t.text + "'"));
    next();
  }
  bool acceptPunct(const char* p) {
    if (peek().kind == Tok::Punct && peek().text == p) { next(); return true; }
    return false;
  }
  double number(const char* what) {
    const Token& t = expect(Tok::Number, what);
    char* end = nullptr;
    const double v = std::strtod(t.text.c_str(), &end);
    if (end == nullptr || *end != '\0') fail(t, std::string("malformed number '") + t.text + "' for " + what);
    return v;
  }
  std::int64_t integer(const char* what) {
    const Token& t = expect(Tok::Number, what);
    char* end = nullptr;
    const long long v = std::strtoll(t.text.c_str(), &end, 0);
    if (end == nullptr || *end != '\0') fail(t, std::string("expected an integer for ") + what + ", found '" + t.text + "'");
    return v;
  }
  void skipLine(std::size_t line) {
    while (peek().kind != Tok::End && peek().line == line) next();
  }
  void skipStatement() {
    const Token start = next();
    while (peek().kind != Tok::End && !(peek().kind == Tok::Punct && peek().text == ";")) next();
    if (peek().kind == Tok::End) fail(start, "statement '" + start.text + "' not terminated by ';'");
    next();
  }
  void parseNs() {
    next();
    expectPunct(":");
    // The NS_ block lists symbol names (CM_, BA_DEF_, ...) up to BS_ or BU_.
    while (peek().kind == Tok::Ident && peek().text != "BS_" && peek().text != "BU_") next();
  }
  void parseBu(std::vector<std::string>& nodes) {
    const std::size_t l = next().line;
    expectPunct(":");
    while (peek().kind == Tok::Ident && peek().line == l) nodes.push_back(next().text);
  }
  DbcMessage* findMessage(const Token& where, std::int64_t raw_id) {
    const auto id = static_cast<std::uint32_t>(raw_id) & 0x7FFFFFFFu;
    for (auto& m : *msgs_) {
      const std::uint32_t mid = m.extended ? (m.id | 0x80000000u) : m.id;
      if (mid == static_cast<std::uint32_t>(raw_id) || (!m.extended && m.id == id && raw_id < 0x800)) return &m;
    }
    fail(where, "unknown message id " + std::to_string(raw_id));
  }
  DbcSignal* findSignal(const Token& where, DbcMessage& m, const std::string& name) {
    for (auto& s : m.signals)
      if (s.name == name) return &s;
    fail(where, "message " + m.name + " has no signal '" + name + "'");
  }
  void parseBo() {
    const Token& bo = next();
    const std::size_t l = bo.line;
    const Token& id_tok = peek();
    const std::int64_t raw_id = integer("message id");
    DbcMessage m;
    // DBC marks 29-bit identifiers with bit 31.
    m.extended = (static_cast<std::uint64_t>(raw_id) & 0x80000000ull) != 0;
    m.id = static_cast<std::uint32_t>(raw_id) & 0x1FFFFFFFu;
    if (raw_id < 0 || raw_id > 0xFFFFFFFFll || (!m.extended && m.id > 0x7FF) || (static_cast<std::uint64_t>(raw_id) & 0x60000000ull))
      fail(id_tok, "message id " + id_tok.text + " is out of range");
    m.name = expect(Tok::Ident, "message name").text;
    expectPunct(":");
    const Token& dlc_tok = peek();
    const std::int64_t dlc = integer("message length");
    if (dlc < 0 || dlc > 64 || !isValidFdLength(static_cast<std::uint8_t>(dlc)))
      fail(dlc_tok, "message length " + dlc_tok.text + " is not a CAN or CAN FD length");
    m.length = static_cast<std::uint8_t>(dlc);
    if (peek().kind == Tok::Ident && peek().line == l) m.transmitter = next().text;
    skipLineOrFail(l);
    for (const auto& other : *msgs_)
      if (other.id == m.id && other.extended == m.extended) fail(bo, "duplicate message id " + id_tok.text + " (" + other.name + ")");
    while (peek().kind == Tok::Ident && peek().text == "SG_") m.signals.push_back(parseSg(m));
    msgs_->push_back(std::move(m));
  }
  void skipLineOrFail(std::size_t l) {
    if (peek().kind != Tok::End && peek().line == l) fail(peek(), "unexpected '" + peek().text + "'");
  }
  DbcSignal parseSg(const DbcMessage& m) {
    const Token& sg = next();
    const std::size_t l = sg.line;
    DbcSignal s;
    s.name = expect(Tok::Ident, "signal name").text;
    if (peek().kind == Tok::Ident) {  // multiplexer indicator: M, m<k>
      const Token& mx = next();
      if (mx.text == "M") {
        s.mux = MuxRole::Multiplexor;
      } else if (mx.text.size() > 1 && mx.text[0] == 'm' &&
                 mx.text.find_first_not_of("0123456789", 1) == std::string::npos) {
        s.mux = MuxRole::Multiplexed;
        s.mux_value = std::strtoll(mx.text.c_str() + 1, nullptr, 10);
      } else if (mx.text.size() > 2 && mx.text[0] == 'm' && mx.text.back() == 'M') {
        fail(mx, "signal " + s.name + ": extended multiplexing ('" + mx.text + "') is not supported");
      } else {
        fail(mx, "signal " + s.name + ": malformed multiplexer indicator '" + mx.text + "'");
      }
    }
    expectPunct(":");
    const Token& sb = peek();
    const std::int64_t start = integer("start bit");
    expectPunct("|");
    const Token& lt = peek();
    const std::int64_t len = integer("signal length");
    expectPunct("@");
    const Token& bo = peek();
    const std::int64_t order = integer("byte order (0 or 1)");
    if (order != 0 && order != 1) fail(bo, "byte order must be 0 (Motorola) or 1 (Intel)");
    s.byte_order = order == 1 ? ByteOrder::LittleEndian : ByteOrder::BigEndian;
    if (acceptPunct("+")) s.is_signed = false;
    else if (acceptPunct("-")) s.is_signed = true;
    else fail(peek(), "expected '+' (unsigned) or '-' (signed) after the byte order");
    expectPunct("(");
    s.factor = number("factor");
    expectPunct(",");
    s.offset = number("offset");
    expectPunct(")");
    expectPunct("[");
    s.minimum = number("minimum");
    expectPunct("|");
    s.maximum = number("maximum");
    expectPunct("]");
    s.unit = expect(Tok::String, "unit string").text;
    while (peek().kind == Tok::Ident && peek().line == l) {
      s.receivers.push_back(next().text);
      if (!acceptPunct(",")) break;
    }
    skipLineOrFail(l);
    if (len < 1 || len > 64) fail(lt, "signal " + s.name + ": length " + lt.text + " is not in 1..64");
    if (start < 0 || start >= 512) fail(sb, "signal " + s.name + ": start bit " + sb.text + " is out of range");
    if (s.factor == 0.0) fail(sg, "signal " + s.name + ": factor must not be 0");
    s.start_bit = static_cast<std::uint32_t>(start);
    s.length = static_cast<std::uint32_t>(len);
    if (!s.fits(m.length))
      fail(sg, "signal " + s.name + " does not fit in the " + std::to_string(m.length) + "-byte message " + m.name);
    for (const auto& o : m.signals)
      if (o.name == s.name) fail(sg, "duplicate signal " + s.name + " in message " + m.name);
    if (s.mux == MuxRole::Multiplexor && m.multiplexor())
      fail(sg, "message " + m.name + " has two multiplexors");
    return s;
  }
  void parseCm() {
    const Token& cm = next();
    if (peek().kind == Tok::String) {
      next();
    } else {
      const Token& kind = expect(Tok::Ident, "BU_, BO_, SG_ or EV_ after CM_");
      if (kind.text == "BO_") {
        const Token& idt = peek();
        DbcMessage* m = findMessage(idt, integer("message id"));
        m->comment = expect(Tok::String, "comment").text;
      } else if (kind.text == "SG_") {
        const Token& idt = peek();
        DbcMessage* m = findMessage(idt, integer("message id"));
        const Token& st = expect(Tok::Ident, "signal name");
        findSignal(st, *m, st.text)->comment = expect(Tok::String, "comment").text;
      } else if (kind.text == "BU_" || kind.text == "EV_") {
        expect(Tok::Ident, "name");
        expect(Tok::String, "comment");
      } else {
        fail(kind, "CM_ " + kind.text + " is not a comment kind (BU_, BO_, SG_, EV_)");
      }
    }
    if (!acceptPunct(";")) fail(cm.line == peek().line ? peek() : cm, "CM_ not terminated by ';'");
  }
  void parseBaDef() {
    const Token& def = next();
    std::string scope;
    if (peek().kind == Tok::Ident) scope = next().text;
    const std::string name = expect(Tok::String, "attribute name").text;
    std::string rest;
    while (peek().kind != Tok::End && !(peek().kind == Tok::Punct && peek().text == ";")) rest += next().text + " ";
    if (!acceptPunct(";")) fail(def, "BA_DEF_ not terminated by ';'");
    attribute_scope_[name] = scope;
  }
  void parseBaDefDef() {
    const Token& t = next();
    const std::string name = expect(Tok::String, "attribute name").text;
    const Token& v = next();
    if (v.kind != Tok::Number && v.kind != Tok::String) fail(v, "expected a default value for attribute " + name);
    defaults_[name] = v.text;
    if (!acceptPunct(";")) fail(t, "BA_DEF_DEF_ not terminated by ';'");
  }
  void parseBa() {
    const Token& ba = next();
    const std::string name = expect(Tok::String, "attribute name").text;
    DbcMessage* m = nullptr;
    DbcSignal* s = nullptr;
    if (peek().kind == Tok::Ident) {
      const Token& kind = next();
      if (kind.text == "BO_") {
        const Token& idt = peek();
        m = findMessage(idt, integer("message id"));
      } else if (kind.text == "SG_") {
        const Token& idt = peek();
        m = findMessage(idt, integer("message id"));
        const Token& st = expect(Tok::Ident, "signal name");
        s = findSignal(st, *m, st.text);
      } else if (kind.text == "BU_" || kind.text == "EV_") {
        expect(Tok::Ident, "name");
      } else {
        fail(kind, "BA_ " + kind.text + " is not an attribute target (BU_, BO_, SG_, EV_)");
      }
    }
    const Token& v = next();
    if (v.kind != Tok::Number && v.kind != Tok::String && v.kind != Tok::Ident)
      fail(v, "expected a value for attribute " + name);
    if (!acceptPunct(";")) fail(ba, "BA_ not terminated by ';'");
    if (s) {
      if (name == "GenSigStartValue") s->start_value = std::strtod(v.text.c_str(), nullptr);
    } else if (m) {
      m->attributes[name] = v.text;
    }
  }
  void parseVal() {
    const Token& val = next();
    if (peek().kind != Tok::Number) {  // value table of an environment variable
      skipRestOfStatement(val);
      return;
    }
    const Token& idt = peek();
    DbcMessage* m = findMessage(idt, integer("message id"));
    const Token& st = expect(Tok::Ident, "signal name");
    DbcSignal* s = findSignal(st, *m, st.text);
    while (peek().kind == Tok::Number) {
      const std::int64_t raw = integer("value");
      s->values[raw] = expect(Tok::String, "value label").text;
    }
    if (!acceptPunct(";")) fail(peek(), "expected ';' or 'value \"label\"' in VAL_");
  }
  void parseValTable() {
    const Token& vt = next();
    expect(Tok::Ident, "value table name");
    while (peek().kind == Tok::Number) {
      integer("value");
      expect(Tok::String, "value label");
    }
    if (!acceptPunct(";")) fail(vt, "VAL_TABLE_ not terminated by ';'");
  }
  void skipRestOfStatement(const Token& start) {
    while (peek().kind != Tok::End && !(peek().kind == Tok::Punct && peek().text == ";")) next();
    if (!acceptPunct(";")) fail(start, start.text + " not terminated by ';'");
  }
  void finish() {
    for (auto& m : *msgs_) {
      for (const auto& s : m.signals)
        if (s.mux == MuxRole::Multiplexed && !m.multiplexor())
          throw ParseError{0, 0, "message " + m.name + ": signal " + s.name + " is multiplexed but there is no multiplexor (M)"};
      std::string cycle;
      if (m.attributes.count("GenMsgCycleTime")) cycle = m.attributes["GenMsgCycleTime"];
      else if (defaults_.count("GenMsgCycleTime")) cycle = defaults_["GenMsgCycleTime"];
      if (!cycle.empty()) m.cycle_time_s = std::strtod(cycle.c_str(), nullptr) * 1e-3;
    }
  }

  std::vector<Token> toks_;
  std::size_t pos_ = 0;
  std::vector<DbcMessage>* msgs_ = nullptr;
  std::map<std::string, std::string> attribute_scope_;
  std::map<std::string, std::string> defaults_;
};

}  // namespace

DbcDatabase DbcDatabase::parse(const std::string& text, const std::string& source) {
  DbcDatabase db;
  try {
    Parser(text).run(db.messages_, db.nodes_, db.version_);
  } catch (const ParseError& e) {
    throw InvalidArgument(source + (e.line ? ":" + std::to_string(e.line) : std::string()) + ": " + e.what);
  }
  return db;
}

DbcDatabase DbcDatabase::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open the DBC file");
  std::stringstream ss;
  ss << in.rdbuf();
  DbcDatabase db;
  try {
    Parser(ss.str()).run(db.messages_, db.nodes_, db.version_);
  } catch (const ParseError& e) {
    throw IoError(path, e.line ? static_cast<std::int64_t>(e.offset) : IoError::kNoOffset,
                  (e.line ? "line " + std::to_string(e.line) + ": " : std::string()) + e.what);
  }
  return db;
}

const DbcMessage* DbcDatabase::message(std::uint32_t id, bool extended) const noexcept {
  for (const auto& m : messages_)
    if (m.id == id && m.extended == extended) return &m;
  return nullptr;
}

const DbcMessage* DbcDatabase::messageByName(const std::string& name) const noexcept {
  for (const auto& m : messages_)
    if (m.name == name) return &m;
  return nullptr;
}

const DbcMessage& DbcDatabase::requireMessage(const std::string& name) const {
  const DbcMessage* m = messageByName(name);
  if (!m) throw InvalidArgument("DBC has no message named '" + name + "'");
  return *m;
}

DecodedMessage DbcDatabase::decode(const CanFrame& frame) const {
  const DbcMessage* m = message(frame.id, frame.extended);
  char id[16];
  std::snprintf(id, sizeof(id), "0x%X", frame.id);
  if (!m) throw InvalidArgument(std::string("DBC has no message with id ") + id);
  if (frame.length < m->length)
    throw InvalidArgument("frame " + std::string(id) + " has " + std::to_string(frame.length) + " bytes, message " +
                          m->name + " needs " + std::to_string(m->length));
  DecodedMessage out;
  out.message = m;
  const DbcSignal* mux = m->multiplexor();
  const std::int64_t selector = mux ? mux->rawValue(frame.data.data(), frame.length) : -1;
  for (const auto& s : m->signals) {
    if (s.mux == MuxRole::Multiplexed && s.mux_value != selector) continue;
    DecodedSignal d;
    d.name = s.name;
    d.raw = s.rawValue(frame.data.data(), frame.length);
    d.value = s.decode(frame);
    d.unit = s.unit;
    auto it = s.values.find(d.raw);
    if (it != s.values.end()) d.label = it->second;
    out.signals.push_back(std::move(d));
  }
  return out;
}

CanFrame DbcDatabase::encode(const std::string& message_name, const std::map<std::string, double>& values) const {
  const DbcMessage& m = requireMessage(message_name);
  CanFrame f;
  f.id = m.id;
  f.extended = m.extended;
  f.length = m.length;
  f.fd = m.length > 8;
  for (const auto& kv : values)
    if (!m.signal(kv.first)) throw InvalidArgument("message " + m.name + " has no signal '" + kv.first + "'");
  const DbcSignal* mux = m.multiplexor();
  std::int64_t selector = -1;
  if (mux) {
    auto it = values.find(mux->name);
    selector = it != values.end() ? static_cast<std::int64_t>(std::llround((it->second - mux->offset) / mux->factor))
                                  : static_cast<std::int64_t>(mux->start_value);
  }
  for (const auto& s : m.signals) {
    auto it = values.find(s.name);
    if (s.mux == MuxRole::Multiplexed && s.mux_value != selector) {
      if (it != values.end())
        throw InvalidArgument("signal " + s.name + " of " + m.name + " is sent with multiplexor value " +
                              std::to_string(s.mux_value) + ", not " + std::to_string(selector));
      continue;
    }
    const double v = it != values.end() ? it->second : s.start_value * s.factor + s.offset;
    if (!s.encode(f, v))
      throw InvalidArgument("signal " + m.name + "." + s.name + ": value " + std::to_string(v) + " is outside [" +
                            std::to_string(s.rawMinimumPhysical()) + ", " + std::to_string(s.rawMaximumPhysical()) + "]");
  }
  return f;
}

}  // namespace sylva::hardware
