#include "interruption.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "bpql/support/file_io.hpp"

namespace bpql::cli {

namespace {

// Written before any signal can arrive, read by the handler: only write(2), signal(2) and
// raise(3) there, which are async-signal-safe.
char g_message[4096];
std::size_t g_length = 0;

extern "C" void OnInterrupt(int sig) {
  if (g_length > 0) {
    const ssize_t ignored = ::write(STDERR_FILENO, g_message, g_length);
    (void)ignored;
  }
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

}  // namespace

void SayHowToResumeOnInterrupt(const std::string& run_dir) {
  if (run_dir.empty()) return;  // refused before any run starts
  const int n = std::snprintf(g_message, sizeof g_message,
                              "\nbpql train: interrupted; `bpql train --resume %s` continues the run exactly\n",
                              PrintableText(run_dir).c_str());
  g_length = n > 0 ? std::min(static_cast<std::size_t>(n), sizeof g_message - 1) : 0;
  struct sigaction action {};
  action.sa_handler = OnInterrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESETHAND;
  ::sigaction(SIGINT, &action, nullptr);
  ::sigaction(SIGTERM, &action, nullptr);
}

}  // namespace bpql::cli
