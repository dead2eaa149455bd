#pragma once
/// Checks of the paths a command is given: outputs against inputs (a command must not write over
/// what it reads: opening an output truncates it, and a memory-mapped input truncated under a
/// command is a SIGBUS), and inputs that are not regular files.

#include <cstddef>
#include <span>
#include <string>

namespace tribors::tools {

/// True when `a` and `b` name one existing file: the same path, or a symbolic or hard link to
/// it. False when either does not exist (a new output is no input).
bool SameFile(const std::string& a, const std::string& b);

/// `path` with symbolic links, "." and ".." resolved as far as it exists (weakly_canonical),
/// lexically normalized when that fails: two names of one file, existing or not yet, compare
/// equal (SameFile needs both to exist).
std::string ResolvedPath(const std::string& path);

/// The first of `paths` that repeats an earlier one (the same string, or SameFile), or null.
const std::string* RepeatedFile(std::span<const std::string> paths);

/// The first of `inputs` that is the same file as `output` (SameFile), or null.
const std::string* SameFileAsAny(const std::string& output, std::span<const std::string> inputs);

/// For a command that writes one overlay per image as DIR/<image stem>.png: empty when every
/// image gets its own overlay and none is one of the images; otherwise what is wrong, in a
/// few words naming the files ("a/f.pgm and b/f.pgm would both write DIR/f.png").
std::string OverlayNameClash(const std::string& dir, std::span<const std::string> images);

/// Empty when `path` is a regular file or does not exist (the open reports that); otherwise why
/// it cannot be read as a file: "is a directory", "is a FIFO (named pipe)", "is a device". A
/// FIFO's open() waits for a writer: a command given one would hang.
std::string NotARegularFile(const std::string& path);

/// Empty when `path` can be an output file: it is a regular file or does not exist yet, and its
/// directory exists. Otherwise what is wrong ("is a directory, expected a file", "its directory
/// /x does not exist"), so a command can refuse it before its work instead of after.
std::string OutputFileProblem(const std::string& path);

/// Empty when `dir` can be an output directory: it is a writable directory, or the nearest part
/// of it that exists is one (the rest can be created). Otherwise what is wrong ("/x/f is not a
/// directory", "/x is not writable: Permission denied"), so a command can refuse it before its
/// work instead of after (the calibration was written, then the overlay failed).
std::string OutputDirProblem(const std::string& dir);

/// Writes `bytes` to `path` whole or not at all: into a new file of a unique name beside it
/// (PATH.tmp.XXXXXX, never an existing file), checked, then renamed over PATH. Throws InputError
/// naming `path` (and `what`, e.g. "model file") when `path` exists and is not a regular file (a
/// device such as /dev/full, a directory), when the new file cannot be written in full (disk
/// full) or the rename fails; the new file is removed then and an existing PATH stays as it was.
void WriteFileWhole(const std::string& path, const void* bytes, std::size_t size,
                    const std::string& what);

/// DIR/<stem of image>.png, the overlay file of `image`.
std::string OverlayPath(const std::string& dir, const std::string& image);

}  // namespace tribors::tools
