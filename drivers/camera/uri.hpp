#pragma once
/// Frame sources named by URI:
///
///     replay:/path/run.trrec[?pace=recorded|fast][&loop=0|1][&speed=X]
///     images:/path/image%04d.pgm[?rate=HZ][&loop=0|1][&start=N]     printf pattern, or
///     images:/path/dir[?...]                                         every *.pgm, sorted by name
///     v4l2:/dev/video0[?format=auto|grey|y16|yuyv]
///     gige:<serial | IP address | Aravis device id>[?format=auto|mono8|mono10|mono12|mono16]
///          [&packet_size=B][&resend=0|1]
///          [&reconnect_ms=MIN][&reconnect_max_ms=MAX]
///
/// The part after `<scheme>:` up to the first '?' is taken verbatim (no percent decoding; paths
/// containing '?' are not supported). Options are `key=value` pairs separated by '&'.

#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "drivers/camera/frame_source.hpp"

namespace tribors::camera {

struct SourceUri {
  std::string scheme;  ///< "replay", "images", "v4l2" or "gige"
  std::string target;  ///< path, device node or camera id
  std::vector<std::pair<std::string, std::string>> options;  ///< in order, keys unique

  /// The value of `key`, or null.
  [[nodiscard]] const std::string* option(std::string_view key) const;
};

/// Splits and checks the generic syntax. 0, or -EINVAL with a one-line message in `error` that
/// quotes the URI and says what was expected.
int ParseSourceUri(std::string_view text, SourceUri* out, std::string* error);

/// Whether the `replay:` or `images:` source `uri` reads the file `path`, and how.
struct SourceFileUse {
  enum Kind {
    kNone,      ///< it does not (and always for the other schemes)
    kReads,     ///< its recording or its image: the same file, also through a link, or the same
                ///< resolved path (writing it truncates what the source reads)
    kAmongIts,  ///< for an images: directory or %d pattern, a file with its extension (.pgm for a
                ///< directory) in its directory (written there, it would be read as a frame)
  };
  Kind kind = kNone;
  std::string what;  ///< for a message: "the replay camera's recording", "the images camera's
                     ///< .pgm files"; empty for kNone
  explicit operator bool() const { return kind != kNone; }
};
/// `path` need not exist.
SourceFileUse SourceReadsFile(const SourceUri& uri, const std::string& path);

/// Creates the source named by `uri` (not yet opened; call open()). Null with a one-line message
/// in `error` for a malformed URI, an unknown scheme, an unknown option or a bad option value.
std::unique_ptr<FrameSource> CreateFrameSource(std::string_view uri, std::string* error);

}  // namespace tribors::camera
