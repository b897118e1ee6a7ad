// The files an MJCF model makes MuJoCo open (private to the envs layer): found and checked
// before MuJoCo sees the model, since MuJoCo itself reads whatever a name points to, a fifo
// (forever) or a 300 MB file (whole) included.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::deep {

/// The files that the MJCF model `model_file` (whose text is `text`) names: every
/// `<include file>` (followed into the included text, 20 levels at most) and every asset file
/// of `<mesh>`, `<skin>`, `<hfield>` and `<texture>` (file, and a cube's fileright ...
/// fileback), resolved as MuJoCo 2.2 does: relative to the main model's folder, assets through
/// `<compiler meshdir texturedir assetdir>`. Each must be a regular file, and the model with
/// every file it names within `max_bytes` together: InvalidArgument naming the model, the
/// element and the file otherwise (a fifo, a device, a folder, a file that cannot be read, too
/// much). `files` (if not null) gets the resolved paths, in the order met.
[[nodiscard]] Status CheckMjcfFiles(const std::string& model_file, const std::string& text, std::uint64_t max_bytes,
                                    std::vector<std::string>* files = nullptr);

}  // namespace bpql::deep
