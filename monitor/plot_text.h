// Text for gnuplot scripts and the shell commands that run them, shared by the run
// report (monitor/report.cc) and the sweep plots (deploy/sweep/plots.cc). Header only.
#pragma once

#include <cctype>
#include <string>

namespace direx::monitor {

// A file-name-safe form: every character but letters and digits becomes '_'.
inline std::string Sanitize(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return out.empty() ? "_" : out;
}

// A shell single-quoted string.
inline std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// A gnuplot single-quoted string: a quote inside is doubled.
inline std::string GpQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

}  // namespace direx::monitor
