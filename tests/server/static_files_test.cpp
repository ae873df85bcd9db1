// resolve_static_path: files inside the web root are found; every way of leaving it is refused.
#include "server/static_files.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

using namespace inspire;
namespace fs = std::filesystem;

namespace {

struct Root {
  fs::path base, root;
  Root() {
    base = fs::temp_directory_path() / ("inspire-static-test-" + std::to_string(::getpid()));
    root = base / "web";
    fs::create_directories(root / "assets");
    std::ofstream(root / "index.html") << "x";
    std::ofstream(root / "assets" / "a.js") << "x";
    std::ofstream(root / ".env") << "x";
    std::ofstream(base / "secret.txt") << "x";
    std::error_code ec;
    fs::create_symlink(base / "secret.txt", root / "assets" / "link.txt", ec);
    fs::create_directory_symlink(base, root / "up", ec);
  }
  ~Root() {
    std::error_code ec;
    fs::remove_all(base, ec);
  }
};

}  // namespace

TEST(StaticFiles, ServesFilesInsideTheRoot) {
  Root r;
  EXPECT_EQ(resolve_static_path(r.root, "/")->filename(), "index.html");
  EXPECT_EQ(resolve_static_path(r.root, "/index.html")->filename(), "index.html");
  EXPECT_EQ(resolve_static_path(r.root, "/assets/a.js")->filename(), "a.js");
  EXPECT_FALSE(resolve_static_path(r.root, "/assets/").has_value());
  EXPECT_FALSE(resolve_static_path(r.root, "/missing.js").has_value());
}

TEST(StaticFiles, RefusesEveryWayOut) {
  Root r;
  for (const char* p : {"/../secret.txt", "/assets/../../secret.txt", "/assets/../index.html", "/./index.html",
                        "//secret.txt", "/..", "/../", "/assets/..\\..\\secret.txt", "/%2e%2e/secret.txt",
                        "/%252e%252e/secret.txt", "/.env", "/assets/link.txt", "/up/secret.txt", "secret.txt", "",
                        "/C:/Windows/win.ini", "/assets/a.js\n", "/assets/a.js%00"}) {
    EXPECT_FALSE(resolve_static_path(r.root, p).has_value()) << p;
  }
  const std::string nul("/index.html\0x", 13);
  EXPECT_FALSE(resolve_static_path(r.root, nul).has_value());
  EXPECT_FALSE(resolve_static_path(r.root, "/" + std::string(2000, 'a')).has_value());
  EXPECT_FALSE(resolve_static_path(r.base / "nope", "/index.html").has_value());
}

TEST(StaticFiles, MimeTypes) {
  EXPECT_EQ(mime_type_for("a.js"), "application/javascript");
  EXPECT_EQ(mime_type_for("A.HTML"), "text/html; charset=utf-8");
  EXPECT_EQ(mime_type_for("x.unknown"), "application/octet-stream");
}
