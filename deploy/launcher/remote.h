// Services on other hosts (ExperimentSpec.hosts, ServiceLaunch.host): how the
// launcher reaches a host with the OpenSSH client, what it runs there, and the
// spec a host's services read.
//
// A remote service is `ssh HOST sh -c SCRIPT`: the script starts the binary in
// the host's work folder, prints `direx-remote: HOSTNAME PID` (the launcher
// matches the service's health heartbeats by it), passes SIGTERM on, and stops
// the binary when ssh's stdin closes: the launcher stops a remote service by
// closing that pipe, and a launcher that dies (or a connection that breaks)
// closes it too, so nothing is left running on a host. ssh runs with
// BatchMode=yes (keys only, never a prompt) and StrictHostKeyChecking=yes
// against the spec's known_hosts file; ServerAliveInterval makes a broken link
// end the ssh process within a few intervals.
#pragma once

#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx::launch {

// One host as the launcher reaches it.
struct RemoteHost {
  HostSpec spec;
  std::vector<std::string> ssh_options;  // ssh's arguments before the destination
  std::string destination;               // [user@]address
  std::string bin_dir;                   // the direx binaries there
  std::string work_dir;                  // the run's folder there
};

// The host named `name` in `spec` (it must exist: the spec check holds to it),
// with the launcher's `local_bin_dir` and `run_id` for the defaults.
RemoteHost remote_host(const ExperimentSpec& spec, const std::string& name,
                       const std::string& local_bin_dir, const std::string& run_id);

// `s` quoted for a POSIX shell: 'it'\''s'.
std::string shell_quote(const std::string& s);

// ssh's arguments (after argv[0]) to run `command` (one shell command line) there.
std::vector<std::string> ssh_args(const RemoteHost& host, const std::string& command);

// The command line that runs `program args` in the host's work folder under
// the stdin watchdog above; `program` without a '/' is looked up in PATH there.
std::string remote_service_command(const RemoteHost& host, const std::string& program,
                                   const std::vector<std::string>& args);

// Parses the first `direx-remote: HOSTNAME PID` line of `log`; false if none yet.
bool parse_remote_line(const std::string& log, std::string* hostname, int* pid);

// The spec the services of `host` read: the run's, with this host's address as
// the only DDS interface, its work folder as the run folder, and, with initial
// peers, every address of the run (`local_addresses`, every host) as a peer.
ExperimentSpec spec_for_host(const ExperimentSpec& spec, const RemoteHost& host);

// The run's network for the participants on this machine (the launcher, local
// services): without a discovery server, every host's address is an initial peer.
NetworkConfig local_network(const ExperimentSpec& spec);

// The hosts that a spec's services (and its discovery server) run on, in the
// order of the hosts list.
std::vector<std::string> used_hosts(const ExperimentSpec& spec);

}  // namespace direx::launch
