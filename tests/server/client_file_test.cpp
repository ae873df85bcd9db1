// The file `inspire serve` leaves for local clients: 0600, the server's address and token,
// removed with the server; never written into a folder others may write.
#include "server/client_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using namespace inspire;

namespace {
fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("client-file-test-" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d.parent_path());
  return d;
}
}  // namespace

TEST(ClientFile, WrittenForTheUserAloneAndRemovedWithTheServer) {
  const fs::path dir = scratch("run") / "inspire";
  fs::path written;
  {
    const ClientFile f({dir, "http://127.0.0.1:4321/", "http://127.0.0.1:4321/?token=abcdefabcdefabcdef", "abcdefabcdefabcdef", 4321});
    ASSERT_TRUE(f.error().empty()) << f.error();
    written = f.path();
    EXPECT_EQ(written, dir / "serve-4321.json");
    struct stat st {};
    ASSERT_EQ(::stat(written.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0600u);
    ASSERT_EQ(::stat(dir.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0700u);
    const auto j = nlohmann::json::parse(std::ifstream(written));
    EXPECT_EQ(j["token"], "abcdefabcdefabcdef");
    EXPECT_EQ(j["port"], 4321);
    EXPECT_EQ(j["url"], "http://127.0.0.1:4321/");
    EXPECT_EQ(j["pid"], static_cast<long>(::getpid()));
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);  // no temp file left
  }
  EXPECT_FALSE(fs::exists(written));
}

TEST(ClientFile, RefusesAFolderOthersMayWriteOrASymlink) {
  const fs::path open = scratch("open");
  fs::create_directories(open);
  fs::permissions(open, fs::perms::all, fs::perm_options::replace);
  const ClientFile a({open, "u", "o", "t", 1});
  EXPECT_TRUE(a.path().empty());
  EXPECT_NE(a.error().find("writable by others"), std::string::npos) << a.error();
  EXPECT_FALSE(fs::exists(open / "serve-1.json"));

  const fs::path target = scratch("target"), link = scratch("link");
  fs::create_directories(target);
  fs::permissions(target, fs::perms::owner_all, fs::perm_options::replace);
  fs::create_directory_symlink(target, link);
  const ClientFile b({link, "u", "o", "t", 2});
  EXPECT_TRUE(b.path().empty());
  EXPECT_FALSE(fs::exists(target / "serve-2.json"));
}

TEST(ClientFile, DefaultFolderFollowsXdg) {
  ::setenv("XDG_RUNTIME_DIR", "/run/user/4242", 1);
  EXPECT_EQ(default_client_file_dir(), fs::path("/run/user/4242/inspire"));
  ::unsetenv("XDG_RUNTIME_DIR");
  ::setenv("XDG_CONFIG_HOME", "/home/a/.cfg", 1);
  EXPECT_EQ(default_client_file_dir(), fs::path("/home/a/.cfg/inspire/run"));
}
