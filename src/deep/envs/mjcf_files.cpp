#include "envs/mjcf_files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <filesystem>
#include <regex>

#include <fmt/format.h>

#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

namespace fs = std::filesystem;

std::string WithoutComments(const std::string& text) {
  static const std::regex comment("<!--[\\s\\S]*?-->");
  return std::regex_replace(text, comment, " ");
}

// The value of attribute `name` in the attribute text of one element, or "".
std::string Attribute(const std::string& attributes, const std::string& name) {
  const std::regex pattern("(?:^|\\s)" + name + "\\s*=\\s*(?:\"([^\"]*)\"|'([^']*)')");
  std::smatch m;
  if (!std::regex_search(attributes, m, pattern)) return "";
  return m[1].matched ? m[1].str() : m[2].str();
}

// A regular file of at most `room` bytes, checked on the open descriptor (no hang on a fifo:
// O_NONBLOCK; a device or a folder is not a regular file); its size in *bytes.
Status CheckRegular(const std::string& path, std::uint64_t room, std::uint64_t* bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return Status::InvalidArgument(fmt::format("{}: cannot be read ({})", path, std::strerror(errno)));
  struct stat st {};
  const int rc = ::fstat(fd, &st);
  ::close(fd);
  if (rc != 0 || !S_ISREG(st.st_mode)) return Status::InvalidArgument(fmt::format("{}: is not a regular file", path));
  *bytes = static_cast<std::uint64_t>(st.st_size);
  if (*bytes > room)
    return Status::InvalidArgument(
        fmt::format("{}: is {} bytes, more than the {} bytes left of the model's limit", path, *bytes, room));
  return Status::Ok();
}

}  // namespace

Status CheckMjcfFiles(const std::string& model_file, const std::string& text, std::uint64_t max_bytes,
                      std::vector<std::string>* files) {
  const fs::path base = fs::path(model_file).parent_path();
  std::uint64_t used = text.size();
  if (used > max_bytes) return Status::InvalidArgument(fmt::format("{}: larger than {} bytes", model_file, max_bytes));
  struct Pending {
    std::string text;
    int depth;
  };
  std::deque<Pending> queue{{WithoutComments(text), 0}};
  // The compiler's folders for assets, as MuJoCo takes them: assetdir for both, meshdir and
  // texturedir over it; relative ones from the main model's folder.
  std::string meshdir, texturedir;
  static const std::regex element("<\\s*(include|compiler|mesh|skin|hfield|texture)\\b([^>]*)>");
  static const char* const kAssetAttributes[] = {"file",     "fileright", "fileleft", "fileup",
                                                 "filedown", "filefront", "fileback"};
  auto resolve = [&](const std::string& dir, const std::string& name) {
    const fs::path p(name);
    if (p.is_absolute()) return p.string();
    const fs::path d(dir);
    return ((d.is_absolute() ? d : base / d) / p).lexically_normal().string();
  };
  auto refuse = [&](const std::string& what, const Status& why) {
    return Status::InvalidArgument(fmt::format("{}: {}: {}", PrintableText(model_file), what, why.message()));
  };
  while (!queue.empty()) {
    const Pending item = std::move(queue.front());
    queue.pop_front();
    for (std::sregex_iterator it(item.text.begin(), item.text.end(), element), end; it != end; ++it) {
      const std::string tag = (*it)[1].str(), attributes = (*it)[2].str();
      if (tag == "compiler") {
        const std::string asset = Attribute(attributes, "assetdir");
        const std::string mesh = Attribute(attributes, "meshdir"), texture = Attribute(attributes, "texturedir");
        if (!mesh.empty() || !asset.empty()) meshdir = mesh.empty() ? asset : mesh;
        if (!texture.empty() || !asset.empty()) texturedir = texture.empty() ? asset : texture;
        continue;
      }
      if (tag == "include") {
        const std::string name = Attribute(attributes, "file");
        if (name.empty()) continue;  // MuJoCo's own error
        const std::string path = resolve("", name);
        const std::string what = fmt::format("<include file=\"{}\">", PrintableText(name));
        if (item.depth >= 20) return refuse(what, Status::InvalidArgument("more than 20 levels of includes"));
        std::uint64_t bytes = 0;
        if (Status st = CheckRegular(path, max_bytes - used, &bytes); !st.ok()) return refuse(what, st);
        std::string included;
        if (Status st = ReadRegularFile(path, max_bytes - used, &included); !st.ok()) return refuse(what, st);
        used += included.size();
        if (files != nullptr) files->push_back(path);
        queue.push_back({WithoutComments(included), item.depth + 1});
        continue;
      }
      for (const char* attribute : kAssetAttributes) {
        const std::string name = Attribute(attributes, attribute);
        if (name.empty()) continue;
        const std::string path = resolve(tag == "texture" ? texturedir : meshdir, name);
        std::uint64_t bytes = 0;
        if (Status st = CheckRegular(path, max_bytes - used, &bytes); !st.ok())
          return refuse(fmt::format("<{} {}=\"{}\">", tag, attribute, PrintableText(name)), st);
        used += bytes;
        if (files != nullptr) files->push_back(path);
      }
    }
  }
  return Status::Ok();
}

}  // namespace bpql::deep
