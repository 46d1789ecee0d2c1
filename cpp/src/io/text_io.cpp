// XYZ/CSV text point clouds: whitespace- or comma-separated columns, '#' or '//' comment
// lines, an optional header line naming the columns (x, y, z, intensity, classification,
// return_number, gps_time ...). Without a header the first three columns are x, y, z and
// further columns are ignored (an unnamed fourth column could be anything). Numbers are
// parsed with std::from_chars (locale-independent, exact). A malformed line is an IoError
// with its line number and byte offset; a line with a NaN/inf coordinate is dropped and counted.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <string_view>

#include "io_detail.hpp"

namespace sylva::io::detail {
namespace {

constexpr std::size_t kBlockBytes = std::size_t{4} << 20;
constexpr std::size_t kMaxLineBytes = std::size_t{1} << 20;

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && isSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && isSpace(s.back())) s.remove_suffix(1);
  return s;
}

// '#' and '//' start comments, except "//X,Y,Z" (CloudCompare's header line).
bool isCommentOrBlank(std::string_view line) {
  const std::string_view t = trim(line);
  if (t.empty() || t.front() == '#') return true;
  return t.size() >= 2 && t[0] == '/' && t[1] == '/' && !(t.size() > 2 && (t[2] == 'x' || t[2] == 'X'));
}

bool parseNumber(std::string_view tok, double& value) {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  if (tok.empty()) return false;
  const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), value);
  return r.ec == std::errc() && r.ptr == tok.data() + tok.size();
}

// Splits a line into tokens; comma mode trims spaces and quotes around each field.
void tokenize(std::string_view line, bool comma, std::vector<std::pair<std::string_view, std::size_t>>& out) {
  out.clear();
  std::size_t i = 0;
  const std::size_t n = line.size();
  if (comma) {
    while (i <= n) {
      std::size_t j = line.find(',', i);
      if (j == std::string_view::npos) j = n;
      std::string_view tok = line.substr(i, j - i);
      std::size_t start = i;
      while (!tok.empty() && isSpace(tok.front())) {
        tok.remove_prefix(1);
        ++start;
      }
      while (!tok.empty() && isSpace(tok.back())) tok.remove_suffix(1);
      if (tok.size() >= 2 && tok.front() == '"' && tok.back() == '"') {
        tok = tok.substr(1, tok.size() - 2);
        ++start;
      }
      out.emplace_back(tok, start);
      i = j + 1;
    }
    return;
  }
  while (i < n) {
    while (i < n && isSpace(line[i])) ++i;
    if (i >= n) break;
    std::size_t j = i;
    while (j < n && !isSpace(line[j])) ++j;
    out.emplace_back(line.substr(i, j - i), i);
    i = j;
  }
}

std::string normaliseName(std::string_view tok) {
  std::string s;
  for (char c : tok) {
    if (c == '"' || c == '\'' || c == '/' || c == '#') continue;
    s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return s;
}

class TextReader final : public ReaderBase {
 public:
  TextReader(const std::string& path, const ReadOptions& options, CloudFormat format)
      : ReaderBase(path, format, options) {
    file_.f = std::fopen(path.c_str(), "rb");
    if (!file_.f) throw IoError(path, "cannot open file for reading");
    info_.point_count_known = false;
    info_.min.setConstant(std::numeric_limits<double>::quiet_NaN());
    info_.max = info_.min;
    // Small files get a small buffer; it grows (to kBlockBytes, then for long lines) as needed.
    buf_.resize(static_cast<std::size_t>(std::min<std::uint64_t>(kBlockBytes, std::max<std::uint64_t>(fileSize(path) + 1, 4096))));
    parseHeader();
    if (options_.recentre) peekOrigin();
  }

  std::size_t readChunk(PointCloud& out, std::size_t max_points) override {
    out = PointCloud();
    out.setOrigin(info_.origin);
    std::vector<double> xyz;
    xyz.reserve(3 * std::min<std::size_t>(max_points, 1u << 16));
    std::size_t n = 0;
    const bool attrs = options_.read_attributes;
    std::string_view line;
    while (n < max_points && nextLine(line)) {
      if (isCommentOrBlank(line)) continue;
      double v[3];
      if (!parseData(line, v)) continue;
      xyz.insert(xyz.end(), v, v + 3);
      if (attrs) {
        if (col_i_ >= 0) out.intensity.push_back(static_cast<float>(attr_[0]));
        if (col_c_ >= 0) out.classification.push_back(static_cast<std::uint8_t>(attr_[1]));
        if (col_r_ >= 0) out.return_number.push_back(static_cast<std::uint8_t>(attr_[2]));
        if (col_t_ >= 0) out.timestamp.push_back(attr_[3]);
      }
      ++n;
    }
    out.xyz() = Eigen::Map<const PointMatrix>(xyz.data(), static_cast<Eigen::Index>(n), 3);
    report_.points_read += n;
    if (end_ && !dropped_warned_ && report_.points_dropped_nonfinite > 0) {
      warn(std::to_string(report_.points_dropped_nonfinite) + " points with NaN/inf coordinates dropped");
      dropped_warned_ = true;
    }
    return n;
  }

 private:
  // Next line (without '\n'); false at the end of the file. Sets line_no_ / line_offset_.
  bool nextLine(std::string_view& line) {
    for (;;) {
      const char* base = buf_.data();
      const void* nl = std::memchr(base + begin_, '\n', end_pos_ - begin_);
      if (nl) {
        const std::size_t at = static_cast<std::size_t>(static_cast<const char*>(nl) - base);
        line = std::string_view(base + begin_, at - begin_);
        advance(at + 1);
        return true;
      }
      if (eof_) {
        if (begin_ == end_pos_) {
          end_ = true;
          return false;
        }
        line = std::string_view(base + begin_, end_pos_ - begin_);
        advance(end_pos_);
        return true;
      }
      // Move the partial line to the front and read more behind it.
      const std::size_t rest = end_pos_ - begin_;
      if (rest >= kMaxLineBytes) {
        throw IoError(report_.path, static_cast<std::int64_t>(next_offset_),
                      "line " + std::to_string(next_line_) + " is longer than 1 MiB (not a point cloud text file?)");
      }
      std::memmove(buf_.data(), buf_.data() + begin_, rest);
      if (rest == buf_.size()) buf_.resize(2 * buf_.size());
      begin_ = 0;
      end_pos_ = rest;
      const std::size_t got = std::fread(buf_.data() + rest, 1, buf_.size() - rest, file_.f);
      end_pos_ += got;
      if (got < buf_.size() - rest) eof_ = true;
    }
  }

  void advance(std::size_t to) {
    line_no_ = next_line_;
    line_offset_ = next_offset_;
    next_offset_ += to - begin_;
    ++next_line_;
    begin_ = to;
  }

  [[noreturn]] void lineError(std::size_t column_offset, const std::string& what) const {
    throw IoError(report_.path, static_cast<std::int64_t>(line_offset_ + column_offset),
                  "line " + std::to_string(line_no_) + ": " + what);
  }

  void parseHeader() {
    std::string_view line;
    while (nextLine(line)) {
      if (isCommentOrBlank(line)) continue;
      comma_ = line.find(',') != std::string_view::npos;
      tokenize(line, comma_, tokens_);
      bool numeric = true;
      for (const auto& t : tokens_) {
        double v;
        if (!parseNumber(t.first, v)) numeric = false;
      }
      if (numeric) {
        // No header: rewind to this line so it is read as data.
        pushBack();
        max_col_ = 2;
        return;
      }
      col_x_ = col_y_ = col_z_ = -1;
      for (std::size_t k = 0; k < tokens_.size(); ++k) {
        const std::string name = normaliseName(tokens_[k].first);
        const int col = static_cast<int>(k);
        if (name == "x") col_x_ = col;
        else if (name == "y") col_y_ = col;
        else if (name == "z") col_z_ = col;
        else if (name == "intensity" || name == "i" || name == "scalar_intensity") col_i_ = col;
        else if (name == "classification" || name == "class" || name == "scalar_classification") col_c_ = col;
        else if (name == "return_number" || name == "returnnumber" || name == "scalar_return_number") col_r_ = col;
        else if (name == "gps_time" || name == "gpstime" || name == "time" || name == "timestamp" || name == "t" ||
                 name == "scalar_gps_time") col_t_ = col;
      }
      if (col_x_ < 0 || col_y_ < 0 || col_z_ < 0) {
        lineError(0, "header line does not name x, y and z columns: '" + std::string(trim(line).substr(0, 80)) + "'");
      }
      info_.has_intensity = col_i_ >= 0;
      info_.has_classification = col_c_ >= 0;
      info_.has_return_number = col_r_ >= 0;
      info_.has_timestamp = col_t_ >= 0;
      if (!options_.read_attributes) col_i_ = col_c_ = col_r_ = col_t_ = -1;
      max_col_ = std::max({col_x_, col_y_, col_z_, col_i_, col_c_, col_r_, col_t_});
      return;
    }
    max_col_ = 2;  // an empty file: readChunk returns 0
  }

  void pushBack() {
    begin_ -= static_cast<std::size_t>(next_offset_ - line_offset_);
    next_offset_ = line_offset_;
    next_line_ = line_no_;
  }

  // Parses a data line into v (x, y, z) and attr_; false if the point is dropped (non-finite).
  bool parseData(std::string_view line, double* v) {
    tokenize(line, comma_, tokens_);
    const std::size_t need = static_cast<std::size_t>(max_col_) + 1;
    if (tokens_.size() < need) {
      lineError(0, "expected at least " + std::to_string(need) + (comma_ ? " comma-separated" : "") +
                       " columns, found " + std::to_string(tokens_.size()));
    }
    const int cols[3] = {col_x_, col_y_, col_z_};
    for (int a = 0; a < 3; ++a) v[a] = number(static_cast<std::size_t>(cols[a]));
    if (col_i_ >= 0) attr_[0] = number(static_cast<std::size_t>(col_i_));
    if (col_c_ >= 0) attr_[1] = integer(static_cast<std::size_t>(col_c_), "classification");
    if (col_r_ >= 0) attr_[2] = integer(static_cast<std::size_t>(col_r_), "return number");
    if (col_t_ >= 0) attr_[3] = number(static_cast<std::size_t>(col_t_));
    if (!(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]))) {
      ++report_.points_dropped_nonfinite;
      return false;
    }
    for (int a = 0; a < 3; ++a) v[a] -= info_.origin[a];
    return true;
  }

  double number(std::size_t k) const {
    double value = 0;
    if (!parseNumber(tokens_[k].first, value)) {
      lineError(tokens_[k].second, "column " + std::to_string(k + 1) + " '" +
                                       std::string(tokens_[k].first.substr(0, 40)) + "' is not a number");
    }
    return value;
  }

  double integer(std::size_t k, const char* what) const {
    const double value = number(k);
    if (!(value >= 0 && value <= 255 && value == std::floor(value))) {
      lineError(tokens_[k].second, std::string(what) + " '" + std::string(tokens_[k].first.substr(0, 40)) +
                                       "' is not an integer 0-255");
    }
    return value;
  }

  // Origin = the floored first finite point found in the first block (streaming cannot know
  // the minimum); errors are left to the real read.
  void peekOrigin() {
    std::string_view rest(buf_.data() + begin_, end_pos_ - begin_);
    const int cols[3] = {col_x_, col_y_, col_z_};
    std::vector<std::pair<std::string_view, std::size_t>> toks;
    while (!rest.empty()) {
      const auto nl = rest.find('\n');
      const std::string_view line = rest.substr(0, nl);
      rest = nl == std::string_view::npos ? std::string_view() : rest.substr(nl + 1);
      if (isCommentOrBlank(line)) continue;
      tokenize(line, comma_, toks);
      if (toks.size() < static_cast<std::size_t>(max_col_) + 1) return;
      Eigen::Vector3d p;
      bool ok = true;
      for (int a = 0; a < 3; ++a) ok = ok && parseNumber(toks[static_cast<std::size_t>(cols[a])].first, p[a]);
      if (!ok) return;
      if (p.allFinite()) {
        info_.origin = floorOrigin(p);
        return;
      }
    }
  }

  File file_;
  std::vector<char> buf_;
  std::size_t begin_ = 0, end_pos_ = 0;
  bool eof_ = false, end_ = false, comma_ = false, dropped_warned_ = false;
  std::uint64_t line_no_ = 0, line_offset_ = 0, next_line_ = 1, next_offset_ = 0;
  int col_x_ = 0, col_y_ = 1, col_z_ = 2, col_i_ = -1, col_c_ = -1, col_r_ = -1, col_t_ = -1, max_col_ = 2;
  double attr_[4] = {0, 0, 0, 0};
  std::vector<std::pair<std::string_view, std::size_t>> tokens_;
};

void appendNumber(std::string& s, double v) {
  char tmp[32];
  const auto r = std::to_chars(tmp, tmp + sizeof(tmp), v);  // shortest exact round trip
  s.append(tmp, r.ptr);
}

}  // namespace

std::unique_ptr<ReaderBase> openText(const std::string& path, const ReadOptions& options, CloudFormat format) {
  return std::make_unique<TextReader>(path, options, format);
}

void writeText(const std::string& path, const PointCloud& cloud, CloudFormat format) {
  checkWritable(cloud, path);
  const char sep = format == CloudFormat::Csv ? ',' : ' ';
  File file;
  file.f = std::fopen(path.c_str(), "wb");
  if (!file.f) throw IoError(path, "cannot open file for writing");
  std::string s = std::string("x") + sep + "y" + sep + "z";
  if (cloud.hasIntensity()) s += std::string(1, sep) + "intensity";
  if (cloud.hasClassification()) s += std::string(1, sep) + "classification";
  if (cloud.hasReturnNumber()) s += std::string(1, sep) + "return_number";
  if (cloud.hasTimestamp()) s += std::string(1, sep) + "gps_time";
  s += '\n';
  const Eigen::Vector3d o = cloud.origin();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    for (int a = 0; a < 3; ++a) {
      if (a) s += sep;
      appendNumber(s, cloud.xyz()(r, a) + o[a]);
    }
    if (cloud.hasIntensity()) (s += sep), appendNumber(s, static_cast<double>(cloud.intensity[i]));
    if (cloud.hasClassification()) (s += sep), s += std::to_string(cloud.classification[i]);
    if (cloud.hasReturnNumber()) (s += sep), s += std::to_string(cloud.return_number[i]);
    if (cloud.hasTimestamp()) (s += sep), appendNumber(s, cloud.timestamp[i]);
    s += '\n';
    if (s.size() > (1u << 20) || i + 1 == cloud.size()) {
      if (std::fwrite(s.data(), 1, s.size(), file.f) != s.size()) throw IoError(path, "cannot write");
      s.clear();
    }
  }
  std::FILE* f = file.f;
  file.f = nullptr;
  if (std::fclose(f) != 0) throw IoError(path, "cannot finish writing (disk full?)");
}

}  // namespace sylva::io::detail
