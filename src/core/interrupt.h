// Ctrl-C, SIGTERM and SIGHUP end a program without leaving half-written output behind.
//
// InstallInterruptHandler() blocks those signals in every thread (so it must run first in main(),
// before any worker thread exists) and waits for them in a thread of its own. On a signal it
// removes every path registered with RemoveOnInterrupt() (the staging folders of StagedDirectory),
// says on stderr what it removed, and exits with status 128 + signal number (130 for Ctrl-C, 143
// for SIGTERM). A SIGKILL (the kernel's OOM killer) cannot be caught: StagedDirectory names the
// staging folder such a run leaves behind at the next run instead.
//
// It also ignores SIGXFSZ, so that a write over the file-size limit (ulimit -f) fails with EFBIG
// and is reported naming its file (core/fs.h DescribeWriteError) instead of killing the program.
//
// Without InstallInterruptHandler (libraries, tests) the signals keep their default action.
#pragma once

#include <filesystem>
#include <mutex>
#include <string>

namespace gth {

void InstallInterruptHandler(const std::string& program);

// `path` is removed (recursively) if the program is interrupted before ForgetOnInterrupt(path).
void RemoveOnInterrupt(const std::filesystem::path& path);
// `path` is left in place and named, with `why`, in the interrupt message (a streamed run's
// finished frames, which the next run resumes).
void KeepOnInterrupt(const std::filesystem::path& path, const std::string& why);
// Either registration ends.
void ForgetOnInterrupt(const std::filesystem::path& path);

// Held while a registered path is moved into place, so that an interrupt finds it either staged
// (and removes it) or committed (and leaves it), never half-renamed.
std::recursive_mutex& InterruptMutex();

// Child processes inherit the blocked signal mask and the ignored SIGXFSZ: call this in the child
// between fork and exec (async-signal-safe) so that the child starts with the default ones.
void UnblockInterruptSignalsInChild();

}  // namespace gth
