#include "deploy/launcher/remote.h"

#include <cmath>
#include <set>
#include <sstream>

namespace direx::launch {
namespace {

std::string seconds_text(double s) {
  return std::to_string(static_cast<long>(std::max(1.0, std::ceil(s))));
}

void add_peer(NetworkConfig& net, const std::string& address) {
  for (const std::string& p : net.initial_peers())
    if (p == address || p.rfind(address + ":", 0) == 0) return;
  net.add_initial_peers(address);
}

// Every address of the run as an initial peer (when no discovery server is named).
void add_run_peers(const ExperimentSpec& spec, NetworkConfig& net) {
  if (!net.discovery_server().empty() || spec.hosts().empty()) return;
  for (const std::string& a : spec.network().interfaces()) add_peer(net, a);
  for (const HostSpec& h : spec.hosts()) add_peer(net, h.address());
}

}  // namespace

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

RemoteHost remote_host(const ExperimentSpec& spec, const std::string& name,
                       const std::string& local_bin_dir, const std::string& run_id) {
  RemoteHost host;
  for (const HostSpec& h : spec.hosts())
    if (h.name() == name) host.spec = h;
  const HostSpec& h = host.spec;
  host.destination = (h.user().empty() ? "" : h.user() + "@") + h.address();
  host.bin_dir = h.bin_dir().empty() ? local_bin_dir : h.bin_dir();
  host.work_dir =
      h.work_dir().empty() ? "/tmp/direx-remote/" + run_id + "/" + h.name() : h.work_dir();
  const SshConfig& ssh = spec.ssh();
  const std::string identity = h.identity_file().empty() ? ssh.identity_file() : h.identity_file();
  const std::string known = h.known_hosts().empty() ? ssh.known_hosts() : h.known_hosts();
  const double connect = ssh.connect_timeout_s() > 0 ? ssh.connect_timeout_s() : 10;
  const double alive = ssh.alive_interval_s() > 0 ? ssh.alive_interval_s() : 1;
  auto& o = host.ssh_options;
  o = {"-o", "BatchMode=yes",
       "-o", "StrictHostKeyChecking=yes",
       "-o", "ConnectTimeout=" + seconds_text(connect),
       "-o", "ServerAliveInterval=" + seconds_text(alive),
       "-o", "ServerAliveCountMax=3",
       "-o", "LogLevel=ERROR",
       "-o", "GSSAPIAuthentication=no"};
  if (!identity.empty()) o.insert(o.end(), {"-i", identity, "-o", "IdentitiesOnly=yes"});
  if (!known.empty()) o.insert(o.end(), {"-o", "UserKnownHostsFile=" + known});
  if (h.ssh_port() != 0) o.insert(o.end(), {"-p", std::to_string(h.ssh_port())});
  for (const std::string& extra : ssh.options()) o.insert(o.end(), {"-o", extra});
  return host;
}

std::vector<std::string> ssh_args(const RemoteHost& host, const std::string& command) {
  std::vector<std::string> args = host.ssh_options;
  args.insert(args.end(), {host.destination, command});
  return args;
}

std::string remote_service_command(const RemoteHost& host, const std::string& program,
                                   const std::vector<std::string>& args) {
  std::string line = program.find('/') == std::string::npos ? program : shell_quote(program);
  for (const std::string& a : args) line += " " + shell_quote(a);
  // fd 3 keeps ssh's stdin for the watchdog: an asynchronous command's stdin
  // is /dev/null. The watchdog's output goes nowhere, so that the session
  // ends when the service does.
  // The trap comes first: a SIGTERM at any point stops the service. fd 3
  // keeps ssh's stdin for the watchdog (an asynchronous command's stdin is
  // /dev/null); the watchdog's output goes nowhere, so that the session ends
  // when the service does.
  const std::string script =
      "cd " + shell_quote(host.work_dir) +
      " || exit 1\n"
      "t=; p=\n"
      "trap 't=1; [ -n \"$p\" ] && kill -TERM $p 2>/dev/null' TERM HUP INT\n"
      "exec 3<&0\n" +
      line +
      " </dev/null &\n"
      "p=$!\n"
      "[ -n \"$t\" ] && kill -TERM $p 2>/dev/null\n"
      "echo \"direx-remote: $(uname -n) $p\" >&2\n"
      "( cat <&3 >/dev/null 2>&1; kill -TERM $p 2>/dev/null ) >/dev/null 2>&1 &\n"
      "exec 3<&-\n"
      "while :; do wait $p; s=$?; kill -0 $p 2>/dev/null || break; done\n"
      "exit $s\n";
  return "exec sh -c " + shell_quote(script);
}

bool parse_remote_line(const std::string& log, std::string* hostname, int* pid) {
  const std::string tag = "direx-remote: ";
  const size_t at = log.find(tag);
  if (at == std::string::npos) return false;
  const size_t end = log.find('\n', at);
  if (end == std::string::npos) return false;
  std::istringstream line(log.substr(at + tag.size(), end - at - tag.size()));
  std::string name;
  int p = 0;
  if (!(line >> name >> p) || p <= 0) return false;
  *hostname = name;
  *pid = p;
  return true;
}

ExperimentSpec spec_for_host(const ExperimentSpec& spec, const RemoteHost& host) {
  ExperimentSpec out = spec;
  NetworkConfig& net = *out.mutable_network();
  net.clear_interfaces();
  net.add_interfaces(host.spec.address());
  add_run_peers(spec, net);
  out.set_run_dir(host.work_dir);
  return out;
}

NetworkConfig local_network(const ExperimentSpec& spec) {
  NetworkConfig net = spec.network();
  add_run_peers(spec, net);
  return net;
}

std::vector<std::string> used_hosts(const ExperimentSpec& spec) {
  std::set<std::string> named;
  for (const ServiceLaunch& s : spec.services())
    if (!s.host().empty()) named.insert(s.host());
  if (spec.discovery().start() && !spec.discovery().host().empty())
    named.insert(spec.discovery().host());
  std::vector<std::string> out;
  for (const HostSpec& h : spec.hosts())
    if (named.count(h.name())) out.push_back(h.name());
  return out;
}

}  // namespace direx::launch
