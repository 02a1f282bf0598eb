// Reading and writing users' time series: CSV (one column per dimension, an
// optional header line) and NumPy .npy files (float64 or float32, C order,
// 1-D or 2-D). In files, rows are time steps and columns dimensions, as in
// NumPy's (T, D) convention; in memory, a series is D x T (rows are
// dimensions, columns time steps), as everywhere in the learner.
#pragma once

#include <Eigen/Dense>
#include <stdexcept>
#include <string>
#include <vector>

namespace direx::learner {

/// A bad series file. what() starts with "<path>:<line>:<column>: " where the
/// position is known (line and column count from 1; for .npy files the line is
/// the array row and the column the array column), so that a user can find
/// the bad value.
class SeriesFileError : public std::invalid_argument {
 public:
  SeriesFileError(const std::string& path, long line, long column, const std::string& message);
  const std::string& path() const { return path_; }
  long line() const { return line_; }
  long column() const { return column_; }

 private:
  std::string path_;
  long line_, column_;
};

/// A series read from a file, D x T, and the column names of a CSV header
/// (empty if none).
struct Series {
  Eigen::MatrixXd values;
  std::vector<std::string> names;
};

/// Reads a CSV file: fields separated by commas (or, if the first data line has
/// no comma, by whitespace or semicolons); a first line whose fields are not
/// all numbers is a header. Throws SeriesFileError for an empty file, a
/// ragged row, a field that is not a number, NaN or Inf.
Series ReadCsv(const std::string& path);

/// Reads a .npy file (format 1.0-3.0, '<f8' or '<f4', C order, 1-D or 2-D).
/// A 1-D array of length T is one dimension. Throws SeriesFileError as ReadCsv.
Series ReadNpy(const std::string& path);

/// ReadNpy for paths ending in ".npy", ReadCsv otherwise.
Series ReadSeries(const std::string& path);

/// Throws SeriesFileError naming `path` unless the series has `dims` rows.
void RequireDimensions(const Series& series, int dims, const std::string& path,
                       const std::string& what);

/// Writes a D x T series as T rows of D columns, with an optional header; the
/// values are written with 17 significant digits, so that they read back
/// bit-exactly.
void WriteCsv(const std::string& path, const Eigen::MatrixXd& series,
              const std::vector<std::string>& names = {});

/// Writes a D x T series as a (T, D) float64 .npy file, or (T,) if D == 1
/// and `squeeze`.
void WriteNpy(const std::string& path, const Eigen::MatrixXd& series, bool squeeze = true);

/// WriteNpy (always (T, D), as the Python module returns) for paths ending in
/// ".npy", WriteCsv otherwise.
void WriteSeries(const std::string& path, const Eigen::MatrixXd& series,
                 const std::vector<std::string>& names = {});

}  // namespace direx::learner
