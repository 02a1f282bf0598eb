#include "learner/series_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

namespace direx::learner {
namespace {

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/series_io_" + name;
}

std::string WriteText(const std::string& name, const std::string& text) {
  const std::string path = TempPath(name);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
  return path;
}

// A hand-made .npy file: version 1, the given header dict and raw data bytes.
std::string WriteNpyBytes(const std::string& name, std::string dict, const std::string& data) {
  while ((10 + dict.size() + 1) % 64 != 0) dict += ' ';
  dict += '\n';
  std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(dict.size() & 0xff);
  bytes += static_cast<char>(dict.size() >> 8);
  return WriteText(name, bytes + dict + data);
}

template <typename T>
std::string Bytes(std::initializer_list<T> values) {
  std::string s;
  for (T v : values) s.append(reinterpret_cast<const char*>(&v), sizeof v);
  return s;
}

// Expects a SeriesFileError whose message names the file and the position.
template <typename F>
void ExpectFileError(F f, const std::string& path, long line, long column, const std::string& words,
                     const char* line_word = "line") {
  try {
    f();
    FAIL() << "no error for " << path;
  } catch (const SeriesFileError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find(path), 0u) << what;
    EXPECT_EQ(e.line(), line) << what;
    EXPECT_EQ(e.column(), column) << what;
    if (line > 0) {
      EXPECT_NE(what.find(std::string(line_word) + " " + std::to_string(line)), std::string::npos)
          << what;
    }
    if (column > 0) {
      EXPECT_NE(what.find("column " + std::to_string(column)), std::string::npos) << what;
    }
    EXPECT_NE(what.find(words), std::string::npos) << what;
  }
}

TEST(SeriesIo, CsvWithHeaderIsColumnsByTime) {
  const std::string path = WriteText("header.csv", "a, b\n1,2\n\n3 ,4.5e-1\n-5,6\n");
  const Series s = ReadCsv(path);
  ASSERT_EQ(s.values.rows(), 2);
  ASSERT_EQ(s.values.cols(), 3);
  EXPECT_EQ(s.names, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(s.values(0, 1), 3.0);
  EXPECT_EQ(s.values(1, 1), 0.45);
  EXPECT_EQ(s.values(0, 2), -5.0);
}

TEST(SeriesIo, CsvWithoutHeaderAndWhitespaceSeparated) {
  const Series s = ReadCsv(WriteText("plain.txt", "1 2 3\n4\t5 6\n"));
  EXPECT_TRUE(s.names.empty());
  ASSERT_EQ(s.values.rows(), 3);
  EXPECT_EQ(s.values(2, 1), 6.0);
}

TEST(SeriesIo, CsvRoundTripIsBitExact) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Random(3, 50);
  m(1, 7) = 1.0 / 3.0;
  m(2, 9) = -std::numeric_limits<double>::denorm_min();
  const std::string path = TempPath("round.csv");
  WriteCsv(path, m, {"x", "y", "z"});
  const Series s = ReadSeries(path);
  EXPECT_EQ(s.values, m);
  EXPECT_EQ(s.names, (std::vector<std::string>{"x", "y", "z"}));
}

TEST(SeriesIo, NpyRoundTripIsBitExactAndCOrder) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Random(2, 30);
  const std::string path = TempPath("round.npy");
  WriteNpy(path, m);
  EXPECT_EQ(ReadSeries(path).values, m);
  // The file is (T, D) in C order: element (t, d) at t * D + d.
  std::ifstream in(path, std::ios::binary);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string bytes = buffer.str();
  ASSERT_EQ(bytes.size() % 64, (60u * 8) % 64);
  EXPECT_NE(bytes.find("'shape': (30, 2)"), std::string::npos);
  double v = 0;
  std::memcpy(&v, bytes.data() + bytes.size() - 60 * 8 + (5 * 2 + 1) * 8, 8);
  EXPECT_EQ(v, m(1, 5));
}

TEST(SeriesIo, NpyFloat32OneDimensionalAndFortranOrder) {
  const Series f =
      ReadNpy(WriteNpyBytes("f4.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }",
                            Bytes<float>({0.5f, -1.25f, 2.0f})));
  ASSERT_EQ(f.values.rows(), 1);
  EXPECT_EQ(f.values(0, 1), -1.25);
  // Fortran order (T=2, D=2): column 0 first.
  const Series g = ReadNpy(
      WriteNpyBytes("fortran.npy", "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 2), }",
                    Bytes<double>({1, 2, 3, 4})));
  EXPECT_EQ(g.values(0, 1), 2.0);  // (t=1, d=0)
  EXPECT_EQ(g.values(1, 0), 3.0);  // (t=0, d=1)
}

TEST(SeriesIo, CsvRaggedRowNamesLineAndColumn) {
  const std::string path = WriteText("ragged.csv", "x,y\n1,2\n3,4\n5\n");
  ExpectFileError([&] { ReadCsv(path); }, path, 4, 2, "ragged row: 1 fields, expected 2");
  const std::string longer = WriteText("ragged2.csv", "1,2\n3,4,5\n");
  ExpectFileError([&] { ReadCsv(longer); }, longer, 2, 3, "ragged row: 3 fields");
}

TEST(SeriesIo, CsvNanInfAndTextNameTheirField) {
  const std::string nan = WriteText("nan.csv", "1,2,3\n4,NaN,6\n");
  ExpectFileError([&] { ReadCsv(nan); }, nan, 2, 2, "NaN");
  const std::string inf = WriteText("inf.csv", "1,2,3\n4,5,-inf\n");
  ExpectFileError([&] { ReadCsv(inf); }, inf, 2, 3, "infinite");
  const std::string text = WriteText("text.csv", "t,v\n0,1\n1,1.2.3\n");
  ExpectFileError([&] { ReadCsv(text); }, text, 3, 2, "not a number: '1.2.3'");
  const std::string empty_field = WriteText("field.csv", "1,,3\n");
  ExpectFileError([&] { ReadCsv(empty_field); }, empty_field, 1, 2, "empty field");
}

TEST(SeriesIo, EmptyFilesAreErrors) {
  const std::string empty = WriteText("empty.csv", "");
  ExpectFileError([&] { ReadCsv(empty); }, empty, 0, 0, "empty file");
  const std::string header = WriteText("header_only.csv", "a,b\n\n");
  ExpectFileError([&] { ReadCsv(header); }, header, 0, 0, "no data rows after the header");
  const std::string npy = WriteText("empty.npy", "");
  ExpectFileError([&] { ReadSeries(npy); }, npy, 0, 0, "empty file");
  const std::string zero =
      WriteNpyBytes("zero.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (0, 2), }", "");
  ExpectFileError([&] { ReadNpy(zero); }, zero, 0, 0, "empty array");
  ExpectFileError([&] { ReadCsv(TempPath("missing.csv")); }, TempPath("missing.csv"), 0, 0,
                  "cannot open");
}

TEST(SeriesIo, BadNpyFilesNameTheProblem) {
  const std::string nan =
      WriteNpyBytes("nan.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }",
                    Bytes<double>({1, 2, 3, 4, 5, std::numeric_limits<double>::quiet_NaN()}));
  ExpectFileError([&] { ReadNpy(nan); }, nan, 2, 3, "NaN", "row");
  const std::string int64 =
      WriteNpyBytes("i8.npy", "{'descr': '<i8', 'fortran_order': False, 'shape': (2,), }",
                    Bytes<std::int64_t>({1, 2}));
  ExpectFileError([&] { ReadNpy(int64); }, int64, 0, 0, "dtype '<i8' not supported");
  const std::string truncated =
      WriteNpyBytes("short.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (4, 2), }",
                    Bytes<double>({1, 2, 3}));
  ExpectFileError([&] { ReadNpy(truncated); }, truncated, 0, 0, "data size 24 bytes, expected 64");
  const std::string cube =
      WriteNpyBytes("cube.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 1, 1), }",
                    Bytes<double>({1}));
  ExpectFileError([&] { ReadNpy(cube); }, cube, 0, 0, "3-D array");
  const std::string csv = WriteText("not.npy", "1,2\n");
  ExpectFileError([&] { ReadNpy(csv); }, csv, 0, 0, "not a .npy file");
}

TEST(SeriesIo, RequireDimensionsNamesTheFile) {
  const std::string path = WriteText("two.csv", "1,2\n3,4\n");
  const Series s = ReadCsv(path);
  EXPECT_NO_THROW(RequireDimensions(s, 2, path, "the model"));
  ExpectFileError([&] { RequireDimensions(s, 1, path, "the model"); }, path, 0, 0,
                  "2 columns (dimensions), but the model needs 1");
}

}  // namespace
}  // namespace direx::learner
