#include "learner/series_io.h"

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace direx::learner {

namespace {

std::string Position(const std::string& path, long line, long column, const char* line_word) {
  std::string s = path;
  if (line > 0) s += ", " + std::string(line_word) + " " + std::to_string(line);
  if (column > 0) s += ", column " + std::to_string(column);
  return s;
}

bool EndsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

bool IsNpyPath(const std::string& path) { return EndsWith(path, ".npy") || EndsWith(path, ".NPY"); }

std::string Trim(const std::string& s) {
  const char* ws = " \t\r\n";
  const size_t a = s.find_first_not_of(ws);
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(ws) - a + 1);
}

// Splits a CSV line at `sep` (',' or ';'), or at runs of whitespace if sep is ' '.
std::vector<std::string> SplitFields(const std::string& line, char sep) {
  std::vector<std::string> out;
  if (sep == ' ') {
    std::istringstream ss(line);
    std::string f;
    while (ss >> f) out.push_back(f);
    return out;
  }
  std::string field;
  std::istringstream ss(line);
  while (std::getline(ss, field, sep)) out.push_back(Trim(field));
  if (!line.empty() && line.back() == sep) out.emplace_back();
  return out;
}

// Parses a whole field as a double; false if it is not a number.
bool ParseNumber(const std::string& field, double* value) {
  if (field.empty()) return false;
  const char* begin = field.c_str();
  char* end = nullptr;
  errno = 0;
  *value = std::strtod(begin, &end);
  return end != begin && *end == '\0';
}

}  // namespace

SeriesFileError::SeriesFileError(const std::string& path, long line, long column,
                                 const std::string& message)
    : std::invalid_argument(message), path_(path), line_(line), column_(column) {}

namespace {

[[noreturn]] void CsvError(const std::string& path, long line, long column,
                           const std::string& message) {
  throw SeriesFileError(path, line, column, Position(path, line, column, "line") + ": " + message);
}

[[noreturn]] void NpyError(const std::string& path, long row, long column,
                           const std::string& message) {
  throw SeriesFileError(path, row, column, Position(path, row, column, "row") + ": " + message);
}

}  // namespace

Series ReadCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) CsvError(path, 0, 0, "cannot open file");
  Series series;
  std::vector<double> values;
  std::string raw;
  long line_number = 0, rows = 0;
  size_t columns = 0;
  char sep = 0;
  while (std::getline(in, raw)) {
    ++line_number;
    const std::string line = Trim(raw);
    // Blank lines and '#' comments carry no data.
    if (line.empty() || line[0] == '#') continue;
    if (sep == 0)
      sep = line.find(',') != std::string::npos   ? ','
            : line.find(';') != std::string::npos ? ';'
                                                  : ' ';
    const std::vector<std::string> fields = SplitFields(line, sep);
    // The first line is a header if none of its fields is a number.
    if (columns == 0 && rows == 0 && series.names.empty()) {
      bool any_number = false;
      double v = 0;
      for (const auto& f : fields) any_number = any_number || ParseNumber(f, &v);
      if (!any_number) {
        series.names = fields;
        columns = fields.size();
        continue;
      }
    }
    if (columns == 0) columns = fields.size();
    if (fields.size() != columns) {
      CsvError(path, line_number, static_cast<long>(std::min(fields.size(), columns) + 1),
               "ragged row: " + std::to_string(fields.size()) + " fields, expected " +
                   std::to_string(columns) +
                   (series.names.empty() ? " (as in the first row)" : " (as in the header)"));
    }
    for (size_t c = 0; c < fields.size(); ++c) {
      double v = 0;
      const long column = static_cast<long>(c + 1);
      if (fields[c].empty()) CsvError(path, line_number, column, "empty field");
      if (!ParseNumber(fields[c], &v))
        CsvError(path, line_number, column, "not a number: '" + fields[c] + "'");
      if (std::isnan(v)) CsvError(path, line_number, column, "NaN value");
      if (!std::isfinite(v))
        CsvError(path, line_number, column, "infinite value '" + fields[c] + "'");
      values.push_back(v);
    }
    ++rows;
  }
  if (rows == 0)
    CsvError(path, 0, 0,
             series.names.empty() ? "empty file: no data rows" : "no data rows after the header");
  series.values.resize(static_cast<Eigen::Index>(columns), rows);
  std::copy(values.begin(), values.end(), series.values.data());
  return series;
}

Series ReadNpy(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) NpyError(path, 0, 0, "cannot open file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string bytes = buffer.str();
  if (bytes.empty()) NpyError(path, 0, 0, "empty file");
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0)
    NpyError(path, 0, 0, "not a .npy file (no \\x93NUMPY magic)");
  // Version 1 has a 2-byte header length, versions 2 and 3 a 4-byte one.
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len = 0, header_start = 0;
  auto byte = [&](size_t i) { return static_cast<size_t>(static_cast<unsigned char>(bytes[i])); };
  if (major == 1) {
    header_len = byte(8) | byte(9) << 8;
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) NpyError(path, 0, 0, "truncated header");
    header_len = byte(8) | byte(9) << 8 | byte(10) << 16 | byte(11) << 24;
    header_start = 12;
  } else {
    NpyError(path, 0, 0, "unsupported .npy version " + std::to_string(major));
  }
  if (header_start + header_len > bytes.size()) NpyError(path, 0, 0, "truncated header");
  const std::string header = bytes.substr(header_start, header_len);
  // The header is a Python dict literal: {'descr': '<f8', 'fortran_order': False, 'shape': (T, D),
  // }
  auto value_of = [&](const std::string& key) {
    const size_t k = header.find("'" + key + "'");
    if (k == std::string::npos) NpyError(path, 0, 0, "header has no '" + key + "'");
    const size_t colon = header.find(':', k);
    return Trim(header.substr(colon + 1));
  };
  const std::string descr = value_of("descr");
  size_t item = 0;
  if (descr.rfind("'<f8'", 0) == 0 || descr.rfind("'f8'", 0) == 0) {
    item = 8;
  } else if (descr.rfind("'<f4'", 0) == 0 || descr.rfind("'f4'", 0) == 0) {
    item = 4;
  } else {
    NpyError(path, 0, 0,
             "dtype " + descr.substr(0, descr.find(',')) +
                 " not supported (little-endian float64 '<f8' or float32 '<f4')");
  }
  const bool fortran = value_of("fortran_order").rfind("True", 0) == 0;
  const std::string shape_text = value_of("shape");
  const size_t close = shape_text.find(')');
  if (shape_text.empty() || shape_text[0] != '(' || close == std::string::npos)
    NpyError(path, 0, 0, "bad shape in header");
  std::vector<long> shape;
  std::istringstream ss(shape_text.substr(1, close - 1));
  std::string dim;
  while (std::getline(ss, dim, ',')) {
    dim = Trim(dim);
    if (dim.empty()) continue;
    shape.push_back(std::strtol(dim.c_str(), nullptr, 10));
  }
  if (shape.empty() || shape.size() > 2)
    NpyError(path, 0, 0,
             "a " + std::to_string(shape.size()) + "-D array; expected 1-D (T,) or 2-D (T, D)");
  const long rows = shape[0], cols = shape.size() == 2 ? shape[1] : 1;
  if (rows == 0 || cols == 0)
    NpyError(path, 0, 0, "empty array (shape " + shape_text.substr(0, close + 1) + ")");
  const size_t data_start = header_start + header_len;
  const size_t need = static_cast<size_t>(rows) * static_cast<size_t>(cols) * item;
  if (bytes.size() - data_start != need)
    NpyError(path, 0, 0,
             "data size " + std::to_string(bytes.size() - data_start) + " bytes, expected " +
                 std::to_string(need) + " for shape " + shape_text.substr(0, close + 1));
  Series series;
  series.values.resize(cols, rows);
  const char* data = bytes.data() + data_start;
  for (long r = 0; r < rows; ++r) {
    for (long c = 0; c < cols; ++c) {
      // C order: element (r, c) at r * cols + c; Fortran order: at c * rows + r.
      const size_t index = static_cast<size_t>(fortran ? c * rows + r : r * cols + c);
      double v = 0;
      if (item == 8) {
        std::memcpy(&v, data + index * 8, 8);
      } else {
        float f = 0;
        std::memcpy(&f, data + index * 4, 4);
        v = f;
      }
      if (std::isnan(v)) NpyError(path, r + 1, c + 1, "NaN value");
      if (!std::isfinite(v)) NpyError(path, r + 1, c + 1, "infinite value");
      series.values(c, r) = v;
    }
  }
  return series;
}

Series ReadSeries(const std::string& path) {
  return IsNpyPath(path) ? ReadNpy(path) : ReadCsv(path);
}

void RequireDimensions(const Series& series, int dims, const std::string& path,
                       const std::string& what) {
  if (series.values.rows() != dims)
    throw SeriesFileError(path, 0, 0,
                          path + ": " + std::to_string(series.values.rows()) +
                              " columns (dimensions), but " + what + " needs " +
                              std::to_string(dims));
}

void WriteCsv(const std::string& path, const Eigen::MatrixXd& series,
              const std::vector<std::string>& names) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write " + path);
  if (!names.empty()) {
    for (size_t i = 0; i < names.size(); ++i) out << (i ? "," : "") << names[i];
    out << "\n";
  }
  char buf[32];
  for (Eigen::Index t = 0; t < series.cols(); ++t) {
    for (Eigen::Index d = 0; d < series.rows(); ++d) {
      std::snprintf(buf, sizeof buf, "%.17g", series(d, t));
      out << (d ? "," : "") << buf;
    }
    out << "\n";
  }
  if (!out) throw std::runtime_error("cannot write " + path);
}

void WriteNpy(const std::string& path, const Eigen::MatrixXd& series, bool squeeze) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write " + path);
  const std::string shape =
      squeeze && series.rows() == 1
          ? "(" + std::to_string(series.cols()) + ",)"
          : "(" + std::to_string(series.cols()) + ", " + std::to_string(series.rows()) + ")";
  std::string header = "{'descr': '<f8', 'fortran_order': False, 'shape': " + shape + ", }";
  // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  out.write("\x93NUMPY\x01\x00", 8);
  const char len[2] = {static_cast<char>(header.size() & 0xff),
                       static_cast<char>((header.size() >> 8) & 0xff)};
  out.write(len, 2);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  // Column-major D x T is row-major (T, D): the bytes go out as they are.
  out.write(reinterpret_cast<const char*>(series.data()),
            static_cast<std::streamsize>(series.size() * sizeof(double)));
  if (!out) throw std::runtime_error("cannot write " + path);
}

void WriteSeries(const std::string& path, const Eigen::MatrixXd& series,
                 const std::vector<std::string>& names) {
  if (IsNpyPath(path)) {
    WriteNpy(path, series, /*squeeze=*/false);
  } else {
    WriteCsv(path, series, names);
  }
}

}  // namespace direx::learner
