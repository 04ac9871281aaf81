// Atomic file replacement: write to a hidden temporary file beside the target, then rename it into place,
// so a reader never sees a half-written file. Partners: host/io/atomic_file.cpp, tests/io/test_atomic_file.cpp;
// used by every writer under host/io, host/models and host/eval.
#pragma once

#include <filesystem>
#include <functional>
#include <string_view>

namespace handsplat::io {

// Calls write(tmp) with a fresh temporary path beside `path` (same folder, hidden name carrying the pid and a
// counter, and the SAME extension as `path`, so writers that pick the format from the extension work), then
// renames it onto `path`, replacing any existing file. On any exception from write, or a failed rename, the
// temporary file is removed and the error rethrown; a std::exception whose message does not name `path` is
// rethrown as std::runtime_error "<path>: <message>".
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& tmp)>& write);

// Writes `bytes` verbatim (binary mode) to `path` through write_atomically.
void write_file_atomically(const std::filesystem::path& path, std::string_view bytes);

// The temporary name write_atomically uses: `<dir>/.<filename>.tmp<pid>_<counter><extension>`. Exposed for
// tests and for writers that must stage a file themselves.
std::filesystem::path temp_path_beside(const std::filesystem::path& path);

}  // namespace handsplat::io
