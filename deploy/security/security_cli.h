// `direx security init DIR` (the files of a secured run, docs/security.md) and
// what the launcher does for a run with security.enabled.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx::security {

class SecurityCli {
 public:
  // Adds `security init` to `app`.
  explicit SecurityCli(CLI::App& app);
  bool parsed() const;
  int Run();

 private:
  CLI::App* security_ = nullptr;
  CLI::App* init_ = nullptr;
  std::string dir_;
  int days_ = 3650;
  bool force_ = false;
};

// Makes the CA, one certificate and key per identity (security_identities()),
// the signed governance and each identity's signed permissions in `dir`,
// with the openssl command. Returns "" or an error sentence.
std::string InitSecurityDir(const std::string& dir, int days, bool force);

// For a run with security on: makes security.dir absolute (services may
// start elsewhere) and checks the launcher's own files. "" or an error.
std::string PrepareSecureRun(ExperimentSpec& spec);

// The identity of a launched process (`binary` is a path, `args` its
// arguments), e.g. direx-monitor record -> monitor; its files are checked.
// Empty with `error` set if it has none or its files are bad.
std::string IdentityOfProcess(const ExperimentSpec& spec, const std::string& binary,
                              const std::vector<std::string>& args, std::string* error);

}  // namespace direx::security
