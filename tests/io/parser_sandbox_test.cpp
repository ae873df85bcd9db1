#include "io/parser_sandbox.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"
#include "io/parse_mesh.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

fs::path scratch() {
  const fs::path d = fs::temp_directory_path() / "inspire_parser_sandbox_test" / std::to_string(::getpid());
  fs::create_directories(d);
  return d;
}

fs::path write_file(const std::string& name, const std::string& contents) {
  const fs::path p = scratch() / name;
  std::ofstream(p, std::ios::binary) << contents;
  return p;
}

// A stand-in worker: a shell script that misbehaves as told, to check what the parent makes
// of a worker that crashes, hangs or answers garbage.
fs::path fake_worker(const std::string& name, const std::string& body) {
  const fs::path p = write_file(name, "#!/bin/sh\n" + body + "\n");
  fs::permissions(p, fs::perms::owner_all);
  return p;
}

const char* kTetraObj =
    "o tetra\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    "o quad\nv 2 0 0\nv 3 0 0\nv 3 1 0\nv 2 1 0\nf 5 6 7 8\n";

std::string error_of(MeshParserPool& pool, const fs::path& p, const LoadMeshOptions& o = {}) {
  try {
    pool.parse(p, o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ParserSandbox, WorkerGivesTheSameMeshAsTheParserInProcess) {
  const fs::path obj = write_file("two.obj", kTetraObj);
  LoadMeshOptions direct;
  direct.isolate = false;
  const LoadMeshResult a = parse_mesh_file(obj, direct);
  const LoadMeshResult b = load_mesh(obj);  // isolated by default
  EXPECT_EQ(b.format, a.format);
  EXPECT_EQ(b.dropped_faces, a.dropped_faces);
  ASSERT_EQ(b.mesh.num_faces(), a.mesh.num_faces());
  ASSERT_EQ(b.mesh.num_vertices(), a.mesh.num_vertices());
  EXPECT_TRUE(b.mesh.V.isApprox(a.mesh.V));
  EXPECT_EQ(b.mesh.F, a.mesh.F);
  EXPECT_EQ(b.mesh.face_node, a.mesh.face_node);
  EXPECT_EQ(b.mesh.nodes, a.mesh.nodes);
  EXPECT_EQ(b.up_axis, -1);  // OBJ does not say
}

TEST(ParserSandbox, TheUpAxisCrossesFromTheWorker) {
  const fs::path gltf = write_file("tri.gltf", R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}],"bufferViews":[{"buffer":0,"byteLength":36}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"name":"tri","mesh":0}],"scenes":[{"nodes":[0]}],"scene":0})");
  const LoadMeshResult r = load_mesh(gltf);
  EXPECT_EQ(r.mesh.num_faces(), 1);
  EXPECT_EQ(r.up_axis, 1);  // glTF: +Y
  EXPECT_EQ(r.up_sign, 1);
}

TEST(ParserSandbox, WorkersAreReusedAndServeThreadsAtOnce) {
  MeshParserPool pool(mesh_worker_executable(), 2);
  const fs::path obj = write_file("reuse.obj", kTetraObj);
  std::vector<std::thread> threads;
  std::vector<int> faces(8, 0);
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&, t] {
      for (int k = 0; k < 5; ++k) faces[static_cast<std::size_t>(t)] += pool.parse(obj, {}).mesh.num_faces();
    });
  for (auto& th : threads) th.join();
  for (int f : faces) EXPECT_EQ(f, 5 * 6);
  EXPECT_LE(pool.workers_started(), 2u);  // 40 parses, never more workers than the cap
}

TEST(ParserSandbox, ParserErrorsComeBackAsInputErrorsNamingTheFile) {
  MeshParserPool pool(mesh_worker_executable(), 1);
  const fs::path bad = write_file("garbage.off", "this is not a mesh \x01\x02\x03");
  const std::string e = error_of(pool, bad);
  EXPECT_NE(e.find("garbage.off"), std::string::npos) << e;
  EXPECT_NE(error_of(pool, scratch() / "missing.obj").find("no such file"), std::string::npos);
  // The worker survives its refusals: still one process.
  EXPECT_EQ(pool.parse(write_file("after.obj", kTetraObj), {}).mesh.num_faces(), 6);
  EXPECT_EQ(pool.workers_started(), 1u);
}

TEST(ParserSandbox, ACrashingWorkerCostsOneFileAndTheNextGetsAFreshWorker) {
  MeshParserPool pool(fake_worker("crash.sh", "kill -SEGV $$"), 1);
  const fs::path obj = write_file("crash.obj", kTetraObj);
  const std::string e = error_of(pool, obj);
  EXPECT_NE(e.find("crash.obj"), std::string::npos) << e;
  EXPECT_NE(e.find("crashed"), std::string::npos) << e;
  EXPECT_NE(e.find("SIGSEGV"), std::string::npos) << e;
  EXPECT_NE(error_of(pool, obj).find("crashed"), std::string::npos);
  EXPECT_EQ(pool.workers_started(), 2u);

  MeshParserPool aborting(fake_worker("abort.sh", "kill -ABRT $$"), 1);
  EXPECT_NE(error_of(aborting, obj).find("SIGABRT"), std::string::npos);
  MeshParserPool exiting(fake_worker("exit.sh", "exit 3"), 1);
  EXPECT_NE(error_of(exiting, obj).find("exit 3"), std::string::npos);
}

TEST(ParserSandbox, AHangingWorkerIsEndedAtTheTimeLimit) {
  MeshParserPool pool(fake_worker("hang.sh", "exec sleep 60"), 1);
  LoadMeshOptions o;
  o.time_limit_s = 0.3;
  const std::string e = error_of(pool, write_file("hang.obj", kTetraObj), o);
  EXPECT_NE(e.find("hang.obj"), std::string::npos) << e;
  EXPECT_NE(e.find("time limit"), std::string::npos) << e;
}

TEST(ParserSandbox, AGarbledAnswerIsRefused) {
  // An answer whose length field claims far more than it sends, then the worker exits.
  MeshParserPool liar(fake_worker("liar.sh", "head -c 8 /dev/zero >&3; printf '\\377\\377\\377\\377' >&3; exit 0"), 1);
  EXPECT_FALSE(error_of(liar, write_file("liar.obj", kTetraObj)).empty());
  // A well-framed answer holding a face whose index points past the (zero) vertices.
  std::string answer;
  auto put = [&](auto v) { answer.append(reinterpret_cast<const char*>(&v), sizeof v); };
  put(std::uint8_t{0});
  put(std::uint32_t{3});
  answer += "obj";
  put(std::int32_t{0});
  put(std::int8_t{-1});   // up axis: unknown
  put(std::int8_t{1});    // up sign
  put(std::uint64_t{0});  // vertices
  put(std::uint64_t{1});  // faces
  for (int k = 0; k < 3; ++k) put(std::int32_t{5});
  put(std::uint64_t{1});  // face nodes
  put(std::int32_t{0});
  put(std::uint32_t{1});  // node names
  put(std::uint32_t{1});
  answer += "n";
  std::string framed;
  const std::uint64_t n = answer.size();
  framed.append(reinterpret_cast<const char*>(&n), 8);
  framed += answer;
  const fs::path canned = write_file("answer.bin", framed);
  MeshParserPool bogus(fake_worker("bogus.sh", "cat " + canned.string() + " >&3; exec sleep 60"), 1);
  const std::string e = error_of(bogus, write_file("bogus.obj", kTetraObj));
  EXPECT_NE(e.find("inconsistent"), std::string::npos) << e;
}

TEST(ParserSandbox, MemoryLimitTurnsABlowUpIntoARefusal) {
  // 300k vertices of ASCII OFF: parsing needs far more than the 48 MB the worker may map.
  std::string off = "OFF\n300000 100000 0\n";
  for (int i = 0; i < 300000; ++i) off += std::to_string(i % 97) + " " + std::to_string(i % 89) + " " + std::to_string(i % 83) + "\n";
  for (int i = 0; i < 100000; ++i) off += "3 " + std::to_string(3 * i) + " " + std::to_string(3 * i + 1) + " " + std::to_string(3 * i + 2) + "\n";
  const fs::path big = write_file("big.off", off);
  MeshParserPool pool(mesh_worker_executable(), 1);
  LoadMeshOptions o;
  o.memory_limit_mb = 48;
  const std::string e = error_of(pool, big, o);
  EXPECT_NE(e.find("big.off"), std::string::npos) << e;
  // With the default limit the same file loads.
  EXPECT_EQ(pool.parse(big, {}).mesh.num_faces(), 100000);
}

TEST(ParserSandbox, AMissingWorkerExecutableIsAnInstallError) {
  MeshParserPool pool(scratch() / "no-such-worker", 1);
  EXPECT_THROW(pool.parse(write_file("x.obj", kTetraObj), {}), std::runtime_error);
}
