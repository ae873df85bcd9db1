// `inspire serve` API, in process on an ephemeral loopback port: the artist's workflow end to
// end (upload, streamed suggestions, add, move, glue, mirror, undo / redo, discard, feedback,
// export that loads back), and every bad input the issue names, each answered with a 4xx JSON
// error while the server keeps serving.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <set>
#include <thread>

#include "io/load_mesh.h"
#include "library/model_blobs.h"
#include "library/store.h"
#include "server/mesh_codec.h"
#include "server_fixture.h"

using namespace inspire;
using namespace inspire::test;
using json = nlohmann::json;

namespace {

// Sends a GET of `target` verbatim (no client-side normalization), addressed to the server and
// with its token, and returns status and body.
std::pair<int, std::string> raw_get(const TestServer& t, const std::string& target) {
  const std::string resp = raw_request(t.server->port(), "GET " + target + " HTTP/1.1\r\nHost: " + t.host() +
                                                             "\r\nAuthorization: Bearer " + t.token +
                                                             "\r\nConnection: close\r\n\r\n");
  return {status_of(resp), body_of(resp)};
}

void expect_json_error(const httplib::Result& r, int status, const std::string& what) {
  ASSERT_TRUE(r) << what << ": no response";
  EXPECT_EQ(r->status, status) << what << ": " << r->body;
  const json j = json::parse(r->body, nullptr, false);
  ASSERT_TRUE(j.is_object()) << what << ": body is not JSON: " << r->body;
  EXPECT_TRUE(j.contains("error") && j["error"].is_string() && !j["error"].get<std::string>().empty()) << what;
}

void expect_alive(TestServer& t) {
  auto r = t.client->Get("/api/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

std::string upload_query(TestServer& t, const std::string& sid, const std::string& cls = "Airplane", int index = 1,
                         const std::string& drop = "wing") {
  auto r = t.client->Post(("/api/sessions/" + sid + "/query?name=query.obj").c_str(), obj_without(cls, index, drop),
                          "application/octet-stream");
  EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no response");
  return r ? r->body : "";
}

std::vector<std::pair<std::string, json>> stream(TestServer& t, const std::string& sid, const std::string& params = "") {
  auto r = t.client->Get(("/api/sessions/" + sid + "/suggestions" + params).c_str());
  EXPECT_TRUE(r && r->status == 200);
  if (!r) return {};
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/event-stream");
  return parse_sse(r->body);
}

std::vector<json> suggestions_of(const std::vector<std::pair<std::string, json>>& events) {
  std::vector<json> out;
  for (const auto& [e, d] : events)
    if (e == "model")
      for (const auto& s : d["suggestions"]) out.push_back(s);
  return out;
}

}  // namespace

TEST(ServerApi, StaticFilesAndTraversal) {
  TestServer t;
  auto r = t.client->Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->body.find("Inspire"), std::string::npos);
  r = t.client->Get("/assets/app.js");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/javascript");
  for (const std::string target :
       {"/../secret.txt", "/assets/../../secret.txt", "/%2e%2e/secret.txt", "/%2E%2E%2Fsecret.txt", "/..%2fsecret.txt",
        "/assets/%2e%2e/%2e%2e/secret.txt", "/%252e%252e/secret.txt", "//etc/passwd", "/%2fetc%2fpasswd",
        "/assets/..%5c..%5csecret.txt", "/.%2e/secret.txt", "/etc/passwd", "/index.html%00.js", "/api/../../secret.txt",
        "/api/libraries/..%2f..%2fsecret.txt/models", "/nothing-here.js"}) {
    const auto [status, body] = raw_get(t, target);
    EXPECT_GE(status, 400) << target;
    EXPECT_LT(status, 500) << target;
    EXPECT_EQ(body.find("TOP SECRET"), std::string::npos) << target;
    EXPECT_EQ(body.find("root:"), std::string::npos) << target;
    const json j = json::parse(body, nullptr, false);
    EXPECT_TRUE(j.is_object() && j.contains("error")) << target << " -> " << body;
  }
  expect_alive(t);
}

TEST(ServerApi, BadRequestsGetJsonErrors) {
  TestServer t;
  const std::string sid = t.new_session();
  const std::string s = "/api/sessions/" + sid;
  const std::string unknown = "/api/sessions/0123456789abcdef0123456789abcdef";
  auto& c = *t.client;
  expect_json_error(c.Get(unknown.c_str()), 404, "unknown session");
  expect_json_error(c.Get("/api/sessions/not-a-session"), 404, "malformed session id");
  expect_json_error(c.Post((unknown + "/query?name=a.obj").c_str(), "v 0 0 0", "text/plain"), 404, "upload, unknown session");
  expect_json_error(c.Get("/api/no-such-route"), 404, "unknown route");
  expect_json_error(c.Put("/api/sessions", "{}", "application/json"), 404, "wrong method");

  // Before any query.
  expect_json_error(c.Get((s + "/suggestions").c_str()), 409, "suggestions without a query");
  expect_json_error(c.Post((s + "/parts").c_str(), R"({"library":"testlib","suggestion":"1.0"})", "application/json"), 409,
                    "part without a query");
  expect_json_error(c.Get((s + "/export").c_str()), 409, "export without a query");
  expect_json_error(c.Get((s + "/query/mesh").c_str()), 409, "query mesh without a query");

  // Uploads.
  expect_json_error(c.Post((s + "/query").c_str(), "v 0 0 0", "text/plain"), 400, "upload without a name");
  expect_json_error(c.Post((s + "/query?name=notes.txt").c_str(), "hello", "text/plain"), 415, "not a mesh type");
  expect_json_error(c.Post((s + "/query?name=scene.gltf").c_str(), "{}", "text/plain"), 415, "gltf with external files");
  expect_json_error(c.Post((s + "/query?name=a.obj").c_str(), "", "text/plain"), 400, "empty upload");
  expect_json_error(c.Post((s + "/query?name=a.obj").c_str(), "this is not a mesh\n", "text/plain"), 422, "garbage OBJ");
  expect_json_error(c.Post((s + "/query?name=a.glb").c_str(), std::string(5000, '\x07'), "application/octet-stream"), 422,
                    "corrupt GLB");
  expect_json_error(c.Post((s + "/query?name=a.ply").c_str(), "ply\nformat ascii 1.0\nelement vertex 3\n", "text/plain"), 422,
                    "truncated PLY header");
  expect_json_error(c.Post((s + "/query?name=a.ply").c_str(),
                           "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0\n",
                           "text/plain"),
                    422, "truncated PLY data");
  {
    auto r = c.Post((s + "/query?name=huge.obj").c_str(), std::string((1u << 20) + 10, 'v'), "application/octet-stream");
    expect_json_error(r, 413, "huge upload");
    if (r) {
      EXPECT_NE(r->body.find("too large"), std::string::npos) << r->body;
    }
  }
  auto r = c.Get((s).c_str());
  EXPECT_TRUE(json::parse(r->body)["query"].is_null()) << "a failed upload must not change the session";

  // Query from the library: malformed fields and unknown ids.
  expect_json_error(c.Post((s + "/query/library").c_str(), "", "application/json"), 400, "no body");
  expect_json_error(c.Post((s + "/query/library").c_str(), "{not json", "application/json"), 400, "malformed JSON");
  expect_json_error(c.Post((s + "/query/library").c_str(), "[1,2]", "application/json"), 400, "JSON array");
  expect_json_error(c.Post((s + "/query/library").c_str(), R"({"model":1})", "application/json"), 400, "missing library");
  expect_json_error(c.Post((s + "/query/library").c_str(), R"({"library":7,"model":1})", "application/json"), 400,
                    "library not a string");
  expect_json_error(c.Post((s + "/query/library").c_str(), R"({"library":"nope","model":1})", "application/json"), 404,
                    "unknown library");
  expect_json_error(c.Post((s + "/query/library").c_str(), R"({"library":"testlib","model":"1"})", "application/json"), 400,
                    "model id as string");
  expect_json_error(c.Post((s + "/query/library").c_str(), R"({"library":"testlib","model":999999})", "application/json"),
                    404, "unknown model");
  expect_json_error(c.Post((s + "/query/library").c_str(), R"({"library":"../../etc","model":1})", "application/json"), 404,
                    "library name traversal");
  expect_json_error(c.Post((s + "/query/watch").c_str(), R"({"name":"a.obj"})", "application/json"), 404, "no watch folder");
  expect_json_error(c.Get("/api/libraries/nope/models"), 404, "unknown library models");
  expect_json_error(c.Get("/api/libraries/testlib/models/999999/mesh"), 404, "unknown model mesh");
  expect_json_error(c.Get("/api/libraries/testlib/models/abc/mesh"), 404, "malformed model id");

  // With a query.
  upload_query(t, sid);
  expect_json_error(c.Get((s + "/suggestions?models=0").c_str()), 400, "models=0");
  expect_json_error(c.Get((s + "/suggestions?models=x").c_str()), 400, "models=x");
  expect_json_error(c.Get((s + "/suggestions?libraries=nope").c_str()), 404, "unknown library in stream");
  expect_json_error(c.Get((s + "/suggestions?lambda=1.5").c_str()), 400, "lambda=1.5");
  expect_json_error(c.Get((s + "/suggestions?lambda=x").c_str()), 400, "lambda=x");
  const std::string p = s + "/parts";
  expect_json_error(c.Post(p.c_str(), R"({"library":"testlib"})", "application/json"), 400, "missing suggestion");
  expect_json_error(c.Post(p.c_str(), R"({"library":"testlib","suggestion":"abc"})", "application/json"), 404,
                    "malformed suggestion id");
  expect_json_error(c.Post(p.c_str(), R"({"library":"testlib","suggestion":"999999.0"})", "application/json"), 404,
                    "unknown model in suggestion id");
  expect_json_error(c.Post(p.c_str(), R"({"library":"testlib","suggestion":"1.9999"})", "application/json"), 404,
                    "unknown segment");
  expect_json_error(c.Patch((p + "/77").c_str(), R"({"glue":true})", "application/json"), 404, "unknown part");
  expect_json_error(c.Delete((p + "/77").c_str()), 404, "delete unknown part");
  expect_json_error(c.Get((p + "/77/mesh").c_str()), 404, "unknown part mesh");
  expect_json_error(c.Post((s + "/feedback").c_str(), R"({"library":"testlib","id":"1.0","kind":"bogus"})", "application/json"),
                    400, "bad feedback kind");
  expect_json_error(c.Post((s + "/feedback").c_str(), R"({"library":"testlib","id":"5000.1","kind":"more"})", "application/json"),
                    404, "feedback on unknown id");
  expect_json_error(c.Post((s + "/suggestions/discard").c_str(), R"({"library":"testlib"})", "application/json"), 400,
                    "discard without id");
  expect_json_error(c.Get((s + "/export?format=exe").c_str()), 400, "bad export format");
  expect_json_error(c.Post((s + "/undo").c_str()), 409, "nothing to undo");
  expect_json_error(c.Post((s + "/redo").c_str()), 409, "nothing to redo");

  // A real part, then bad patches of it.
  auto ev = stream(t, sid);
  const auto sugg = suggestions_of(ev);
  ASSERT_FALSE(sugg.empty());
  r = c.Post(p.c_str(), json{{"library", "testlib"}, {"suggestion", sugg[0]["id"]}}.dump(), "application/json");
  ASSERT_EQ(r->status, 201) << r->body;
  const std::string part = p + "/" + std::to_string(json::parse(r->body)["part"]["id"].get<int>());
  auto patch = [&](const std::string& body) { return c.Patch(part.c_str(), body, "application/json"); };
  expect_json_error(patch(R"({"transform":[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0]})"), 400, "15 numbers");
  expect_json_error(patch(R"({"transform":[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,"x"]})"), 400, "non-number");
  expect_json_error(patch(R"({"transform":[1,0,0,0, 0.5,1,0,0, 0,0,1,0, 0,0,0,1]})"), 400, "shear");
  // A slight shear (5%) is refused too, saying what is wrong.
  r = patch(R"({"transform":[2,0,0,0, 0.1,2,0,0, 0,0,2,0, 3,4,5,1]})");
  expect_json_error(r, 400, "slight shear");
  EXPECT_NE(json::parse(r->body)["error"].get<std::string>().find("shear"), std::string::npos) << r->body;
  // What the UI sends: three.js Matrix4.elements of parts rotated, uniformly scaled and moved
  // by the gizmo after round trips through the server's floats (made with the UI's three.js
  // 0.187: Matrix4.compose of position, quaternion and scale after decompose of the stored one).
  for (const char* ui : {
           "[-2.1257243805562496,5.093002483132802,-27.850810844918808,0,23.936226054910144,15.240096632058949,"
           "0.9599729818605754,0,15.12162033794252,-23.40781569058662,-5.434687672882767,0,33.63231909275055,"
           "-36.91942012310028,34.501784324645996,1]",
           "[-0.4285636099126212,-0.17625498567468376,0.1441762092121481,0,0.12078279350365084,0.08453364771095932,"
           "0.46236884188220684,0,-0.1930391568346239,0.444193211536214,-0.030783787301918993,0,60.556331634521484,"
           "-14.658641815185547,-9.543148040771484,1]",
           "[-0.25876430109936455,0.8744928402669536,-0.19857431052725005,0,0.050758985414810075,0.220628015613685,"
           "0.9054696301965397,0,0.8953172677208875,0.24023737871204703,-0.1087264443692379,0,67.80720520019531,"
           "-6.216431617736816,0.6110780239105225,1]"}) {
    r = patch(std::string(R"({"transform":)") + ui + "}");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << ui << ": " << r->body;
    const json sent = json::parse(ui), back = json::parse(r->body)["part"]["transform"];
    for (int k = 0; k < 16; ++k)
      EXPECT_FLOAT_EQ(back[static_cast<std::size_t>(k)].get<float>(), sent[static_cast<std::size_t>(k)].get<float>()) << k;
  }
  expect_json_error(patch(R"({"transform":[-1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})"), 400, "reflection");
  expect_json_error(patch(R"({"transform":[0,0,0,0, 0,0,0,0, 0,0,0,0, 0,0,0,1]})"), 400, "collapse");
  expect_json_error(patch(R"({"transform":[1,0,0,1, 0,1,0,0, 0,0,1,0, 0,0,0,1]})"), 400, "projective row");
  expect_json_error(patch(R"({"transform":[1e30,0,0,0, 0,1e30,0,0, 0,0,1e30,0, 0,0,0,1]})"), 400, "huge");
  expect_json_error(patch(R"({"transform":"identity"})"), 400, "transform as string");
  expect_json_error(patch(R"({"glue":"yes"})"), 400, "glue as string");
  expect_json_error(patch(R"({"colour":"red"})"), 400, "unknown field");
  expect_json_error(patch("nonsense"), 400, "malformed JSON patch");
  expect_alive(t);
}

TEST(ServerApi, ArtistWorkflow) {
  TestServer t;
  auto& c = *t.client;
  const std::string sid = t.new_session(), s = "/api/sessions/" + sid;
  auto libs = t.json_of(c.Get("/api/libraries"));
  ASSERT_EQ(libs["libraries"].size(), 1u);
  EXPECT_EQ(libs["libraries"][0]["name"], "testlib");
  EXPECT_EQ(libs["libraries"][0]["models"], 12);

  const json st = json::parse(upload_query(t, sid));
  EXPECT_EQ(st["query"]["name"], "query.obj");
  const Mesh qmesh = decode_mesh(c.Get((s + "/query/mesh").c_str())->body);
  EXPECT_EQ(qmesh.num_faces(), st["query"]["faces"].get<int>());

  // Streamed page: start, one event per model looked at, library-done, done.
  const auto ev = stream(t, sid);
  ASSERT_GE(ev.size(), 4u);
  EXPECT_EQ(ev.front().first, "start");
  EXPECT_EQ(ev.back().first, "done");
  int models = 0;
  for (const auto& [e, d] : ev) {
    EXPECT_NE(e, "error") << d.dump();
    models += e == "model";
  }
  EXPECT_GE(models, 1);
  const auto sugg = suggestions_of(ev);
  ASSERT_FALSE(sugg.empty());
  for (const auto& sg : sugg) {
    EXPECT_EQ(sg["library"], "testlib");
    EXPECT_FALSE(sg["faces"].empty());
    EXPECT_GE(sg["model_rank"].get<int>(), 1);
  }
  // The wingless airplane should be offered wing-like parts from airplanes.
  bool airplane = false;
  for (const auto& sg : sugg) airplane = airplane || sg["class"] == "Airplane";
  EXPECT_TRUE(airplane);

  // Source model mesh, unit cube.
  const Mesh src = decode_mesh(c.Get(("/api/libraries/testlib/models/" + std::to_string(sugg[0]["model_id"].get<int>()) + "/mesh").c_str())->body);
  EXPECT_GT(src.num_faces(), 0);
  EXPECT_GE(src.V.minCoeff(), -1e-3f);
  EXPECT_LE(src.V.maxCoeff(), 1.001f);

  // Add two parts.
  auto add = [&](const json& sg) {
    auto r = c.Post((s + "/parts").c_str(), json{{"library", sg["library"]}, {"suggestion", sg["id"]}}.dump(), "application/json");
    EXPECT_EQ(r->status, 201) << r->body;
    return json::parse(r->body);
  };
  json a = add(sugg[0]);
  ASSERT_EQ(a["parts"].size(), 1u);
  const int pid = a["part"]["id"];
  EXPECT_TRUE(a["can_undo"].get<bool>());
  const Mesh local = decode_mesh(c.Get((s + "/parts/" + std::to_string(pid) + "/mesh").c_str())->body);
  EXPECT_EQ(local.num_faces(), a["part"]["faces"].get<int>());
  // The local frame is centred on the part; the transform carries it onto the query's box.
  EXPECT_LT(local.V.colwise().mean().norm(), 1e-3f);
  json b = add(sugg.size() > 1 ? sugg[1] : sugg[0]);
  EXPECT_EQ(b["parts"].size(), 2u);

  // Move part 1 by the gizmo's transform; glue; mirror.
  json tf = a["part"]["transform"];
  tf[12] = tf[12].get<double>() + 0.05;
  auto r = c.Patch((s + "/parts/" + std::to_string(pid)).c_str(), json{{"transform", tf}}.dump(), "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_NEAR(json::parse(r->body)["part"]["transform"][12].get<double>(), tf[12].get<double>(), 1e-5);
  r = c.Patch((s + "/parts/" + std::to_string(pid)).c_str(), R"({"glue":true,"mirror":true})", "application/json");
  ASSERT_EQ(r->status, 200);
  EXPECT_TRUE(json::parse(r->body)["part"]["glue"].get<bool>());
  auto mr = c.Get((s + "/parts/" + std::to_string(pid) + "/mesh").c_str());
  const Mesh mirrored = decode_mesh(mr->body);
  // A mirrored copy doubles the part, or the server says why none was made.
  if (mirrored.num_faces() != 2 * local.num_faces()) {
    EXPECT_EQ(mirrored.num_faces(), local.num_faces());
    EXPECT_NE(mr->get_header_value("X-Part-Notes").find("mirror"), std::string::npos);
  }

  // Undo the glue/mirror, redo it.
  json u = t.json_of(c.Post((s + "/undo").c_str()));
  EXPECT_FALSE(u["parts"][0]["glue"].get<bool>());
  json re = t.json_of(c.Post((s + "/redo").c_str()));
  EXPECT_TRUE(re["parts"][0]["glue"].get<bool>());

  // Discard: a replacement from a lower-ranked model, or none when the library is exhausted.
  r = c.Post((s + "/suggestions/discard").c_str(), json{{"library", "testlib"}, {"id", sugg.back()["id"]}}.dump(), "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  const json rep = json::parse(r->body)["replacement"];
  if (!rep.is_null()) {
    EXPECT_NE(rep["id"], sugg.back()["id"]);
    for (const auto& sg : sugg) EXPECT_NE(rep["id"], sg["id"]);
  }

  // More like this, then a new batch for the composite.
  r = c.Post((s + "/feedback").c_str(), json{{"library", "testlib"}, {"id", sugg[0]["id"]}, {"kind", "more"}}.dump(), "application/json");
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body)["feedback"]["testlib"]["more"][0], sugg[0]["id"]);
  const auto ev2 = stream(t, sid);
  EXPECT_EQ(ev2.back().first, "done");

  // Export in the three formats; each loads back with the part meshes in it.
  for (const std::string fmt : {"glb", "obj", "fbx"}) {
    r = c.Get((s + "/export?format=" + fmt).c_str());
    ASSERT_EQ(r->status, 200) << fmt << r->body;
    EXPECT_NE(r->get_header_value("Content-Disposition").find("query-mockup." + fmt), std::string::npos);
    const fs::path f = fs::temp_directory_path() / ("inspire-export-test-" + std::to_string(::getpid()) + "." + fmt);
    if (fmt == "fbx") {
      EXPECT_EQ(r->body.rfind("; FBX ", 0), 0u);  // ASCII FBX (io/export_mesh.cpp)
    }
    std::ofstream(f, std::ios::binary) << r->body;
    const Mesh back = load_mesh(f).mesh;
    fs::remove(f);
    EXPECT_GT(back.num_faces(), qmesh.num_faces()) << fmt;
    EXPECT_GE(back.nodes.size(), 3u) << fmt;  // query + two parts
  }

  // Remove a part; sessions do not see each other's state.
  r = c.Delete((s + "/parts/" + std::to_string(pid)).c_str());
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body)["parts"].size(), 1u);
  const std::string other = t.new_session();
  EXPECT_TRUE(t.json_of(c.Get(("/api/sessions/" + other).c_str()))["parts"].empty());
  EXPECT_TRUE(t.json_of(c.Get(("/api/sessions/" + other).c_str()))["query"].is_null());

  // A library model as the query: it is left out of its own suggestions.
  r = c.Post(("/api/sessions/" + other + "/query/library").c_str(),
             json{{"library", "testlib"}, {"model", sugg[0]["model_id"]}}.dump(), "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  for (const auto& sg : suggestions_of(stream(t, other))) EXPECT_NE(sg["model_id"], sugg[0]["model_id"]);
}

// The library's local signatures are read in the background at start (ServerOptions::warm_up_mb),
// with progress in /api/libraries, up to the memory budget; off, nothing is read until a page
// needs it. Pages work either way.
TEST(ServerApi, WarmUpReportsProgressKeepsToItsBudgetAndPagesWorkEitherWay) {
  for (const std::size_t mb : {std::size_t{4096}, std::size_t{0}, std::size_t{1}}) {
    const bool warm = mb > 0;
    ServerOptions o;
    o.warm_up_mb = mb;
    TestServer t(o);
    json w;
    for (int k = 0; k < 600; ++k) {  // up to a minute
      w = t.json_of(t.client->Get("/api/libraries"))["libraries"][0]["warm"];
      if (!warm || !w["active"].get<bool>()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    EXPECT_EQ(w["total"], 12) << w.dump();
    // 1 MB holds one model's signatures at 1500 samples (about 5 MB unpacked): it stops after one.
    EXPECT_EQ(w["done"], mb == 4096 ? 12 : mb == 1 ? 1 : 0) << w.dump();
    EXPECT_FALSE(w["active"].get<bool>()) << w.dump();
    const std::string sid = t.new_session();
    upload_query(t, sid, "Chair", 2, "leg");
    const auto ev = stream(t, sid);
    ASSERT_FALSE(ev.empty());
    EXPECT_EQ(ev.back().first, "done");
  }
}

// A model whose stored local signatures are damaged: the warm-up passes over it (no crash, the
// others are read), and the server goes on serving.
TEST(ServerApi, WarmUpPassesOverADamagedModel) {
  const fs::path copy = fs::temp_directory_path() / ("inspire-warm-damaged-" + std::to_string(::getpid()) + ".inspire");
  fs::copy_file(server_test_library(), copy, fs::copy_options::overwrite_existing);
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    // Stored signatures of a library older than recipes, damaged: found when first read.
    ASSERT_TRUE(rw.add_blobs(rw.models().front().id, {{kBlobLocal, std::vector<std::uint8_t>{1, 2, 3, 4, 5}}}, {kBlobLocalRecipe}));
  }
  {
    ServerOptions o;
    o.libraries = {copy};
    TestServer t(o);
    json w;
    for (int k = 0; k < 600; ++k) {
      w = t.json_of(t.client->Get("/api/libraries"))["libraries"][0]["warm"];
      if (!w["active"].get<bool>()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    EXPECT_EQ(w["done"], 12) << w.dump();
    EXPECT_FALSE(w["active"].get<bool>()) << w.dump();
    // The warm-up found it damaged: named in the library's list, and pages still come.
    const json damaged = t.json_of(t.client->Get("/api/libraries"))["libraries"][0]["damaged"];
    ASSERT_EQ(damaged.size(), 1u) << damaged.dump();
    EXPECT_NE(damaged[0]["message"].get<std::string>().find("damaged local signatures"), std::string::npos);
    const std::string sid = t.new_session();
    upload_query(t, sid, "Chair", 2, "leg");
    const auto ev = stream(t, sid);
    ASSERT_FALSE(ev.empty());
    EXPECT_EQ(ev.back().first, "done");
    expect_alive(t);
  }
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(copy.string() + suffix);
}

// A model whose signature is damaged no longer refuses the whole library: the server starts
// without it, names it, and serves the rest.
TEST(ServerApi, ADamagedSignatureLeavesOneModelOut) {
  const fs::path copy = fs::temp_directory_path() / ("inspire-d3-damaged-" + std::to_string(::getpid()) + ".inspire");
  fs::copy_file(server_test_library(), copy, fs::copy_options::overwrite_existing);
  std::string victim;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    victim = rw.models().back().path;
    ASSERT_TRUE(rw.add_blobs(rw.models().back().id, {{kBlobD3, std::vector<std::uint8_t>{7, 7, 7}}}));
  }
  {
    ServerOptions o;
    o.libraries = {copy};
    o.warm_up_mb = 0;
    TestServer t(o);
    const json lib = t.json_of(t.client->Get("/api/libraries"))["libraries"][0];
    EXPECT_EQ(lib["models"], 11);
    ASSERT_EQ(lib["damaged"].size(), 1u);
    EXPECT_EQ(lib["damaged"][0]["path"], victim);
    const std::string sid = t.new_session();
    upload_query(t, sid, "Chair", 2, "leg");
    const auto ev = stream(t, sid);
    ASSERT_FALSE(ev.empty());
    EXPECT_EQ(ev.back().first, "done");
  }
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(copy.string() + suffix);
}

TEST(ServerApi, ClientLeavingAStreamDoesNotHurt) {
  TestServer t;
  const std::string sid = t.new_session();
  upload_query(t, sid, "Chair", 2, "leg");
  int chunks = 0;
  auto r = t.client->Get(("/api/sessions/" + sid + "/suggestions").c_str(), [&](const char*, std::size_t) {
    return ++chunks < 2;  // hang up after the first event
  });
  EXPECT_GE(chunks, 1);
  expect_alive(t);
  const auto ev = stream(t, sid);
  ASSERT_FALSE(ev.empty());
  EXPECT_EQ(ev.back().first, "done");
}

TEST(ServerApi, WatchedFolderReloadsSavedFiles) {
  const fs::path dir = fs::temp_directory_path() / ("inspire-watch-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "hull.obj") << obj_without("Airplane", 2, "wing");
  std::ofstream(dir / "notes.txt") << "not a mesh";
  ServerOptions o;
  o.watch_folder = dir;
  o.watch_interval_s = 0.1;
  {
    TestServer t(o);
    auto& c = *t.client;
    json w = t.json_of(c.Get("/api/watch"));
    ASSERT_TRUE(w["enabled"].get<bool>());
    ASSERT_EQ(w["files"].size(), 1u);
    EXPECT_EQ(w["files"][0]["name"], "hull.obj");
    const int v0 = w["files"][0]["version"];
    const std::string sid = t.new_session(), s = "/api/sessions/" + sid;
    for (const char* bad : {R"({"name":"../secret.txt"})", R"({"name":"notes.txt"})", R"({"name":"/etc/passwd"})",
                            R"({"name":"sub/hull.obj"})", R"({"name":".."})"})
      expect_json_error(c.Post((s + "/query/watch").c_str(), bad, "application/json"), 404, bad);
    auto r = c.Post((s + "/query/watch").c_str(), R"({"name":"hull.obj"})", "application/json");
    ASSERT_EQ(r->status, 200) << r->body;
    const int faces0 = json::parse(r->body)["query"]["faces"];
    EXPECT_EQ(json::parse(r->body)["follow"], "hull.obj");
    // The artist saves a changed hull: the version moves on.
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::ofstream(dir / "hull.obj") << obj_without("Airplane", 2, "tail");
    int v = v0;
    for (int k = 0; k < 100 && v == v0; ++k) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      v = t.json_of(c.Get("/api/watch"))["files"][0]["version"];
    }
    EXPECT_GT(v, v0);
    r = c.Post((s + "/query/watch").c_str(), R"({"name":"hull.obj"})", "application/json");
    ASSERT_EQ(r->status, 200);
    EXPECT_NE(json::parse(r->body)["query"]["faces"].get<int>(), faces0);
  }
  fs::remove_all(dir);
}

TEST(ServerApi, PlyWithoutEndHeaderIsRefusedNotHung) {
  // Assimp alone never returns on such a header; the mesh loader refuses it first, and the
  // server passes its message on as a 422 naming the file (upload and watched folder alike).
  const std::string truncated[] = {"ply\nformat ascii 1.0\nelement vertex 3\n",
                                   "PLY\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"};
  const fs::path dir = fs::temp_directory_path() / ("inspire-watch-ply-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "cut.ply") << truncated[0];
  ServerOptions o;
  o.watch_folder = dir;
  o.watch_interval_s = 0.1;
  {
    TestServer t(o);
    auto& c = *t.client;
    const std::string s = "/api/sessions/" + t.new_session();
    auto names_the_problem = [](const httplib::Result& r, const std::string& what) {
      ASSERT_TRUE(r) << what;
      const std::string e = json::parse(r->body, nullptr, false).value("error", "");
      // The missing end_header, or (an upper-case magic line) that the file does not start with "ply".
      EXPECT_TRUE(e.find("end_header") != std::string::npos || e.find("'ply'") != std::string::npos) << what << ": " << e;
      EXPECT_NE(e.find("cut.ply"), std::string::npos) << what << ": " << e;
      EXPECT_EQ(e.find(fs::temp_directory_path().string()), std::string::npos) << what << ": " << e;
    };
    for (const std::string& body : truncated) {
      auto r = c.Post((s + "/query?name=cut.ply").c_str(), body, "application/octet-stream");
      expect_json_error(r, 422, "upload: " + body);
      names_the_problem(r, "upload: " + body);
    }
    auto r = c.Post((s + "/query/watch").c_str(), R"({"name":"cut.ply"})", "application/json");
    expect_json_error(r, 422, "watched file");
    names_the_problem(r, "watched file");
    EXPECT_TRUE(json::parse(c.Get(s.c_str())->body)["query"].is_null()) << "a refused file must not change the session";
    expect_alive(t);
  }
  fs::remove_all(dir);
}

// Every upload goes to a temp file in the server's own folder (inspire-serve-<pid>-*): a file
// the parser refuses is 422 with its message naming the upload, and no upload, refused or
// read, leaves a file behind.
TEST(ServerApi, RefusedUploadsAre422AndLeaveNoFileBehind) {
  ServerOptions o;
  o.max_upload_bytes = 4u << 20;
  TestServer t(o);
  auto& c = *t.client;
  const std::string s = "/api/sessions/" + t.new_session();
  const std::pair<std::string, std::string> refused[] = {
      {"garbage.obj", "this is not a mesh\n"},
      {"cut.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"},
      {"short.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0\n"},
      {"noise.glb", std::string(5000, '\x07')},
      {"empty-faces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"},
      // The issue's crashers of Assimp (SIGABRT, SIGSEGV): refused, by the reader or by the worker's end.
      {"half.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0.5 1 2 3\n"},
      {"zeros.ply", std::string(2u << 20, '\0')}};
  for (const auto& [name, body] : refused) {
    auto r = c.Post((s + "/query?name=" + name).c_str(), body, "application/octet-stream");
    expect_json_error(r, 422, name);
    if (r) {
      const std::string e = json::parse(r->body, nullptr, false).value("error", "");
      EXPECT_NE(e.find(name), std::string::npos) << e;
      EXPECT_EQ(e.find("upload-"), std::string::npos) << "the temp file's name must not show: " << e;
    }
  }
  upload_query(t, t.new_session());
  int folders = 0;
  const std::string prefix = "inspire-serve-" + std::to_string(::getpid()) + "-";
  for (const auto& d : fs::directory_iterator(fs::temp_directory_path()))
    if (d.path().filename().string().rfind(prefix, 0) == 0) {
      ++folders;
      EXPECT_TRUE(fs::is_empty(d.path())) << d.path() << " still holds " << fs::directory_iterator(d.path())->path();
    }
  EXPECT_EQ(folders, 1);
  EXPECT_TRUE(json::parse(c.Get(s.c_str())->body)["query"].is_null()) << "a refused file must not change the session";
  expect_alive(t);
}

// Two libraries on one page: the "done" event ranks their cards together, interleaved by
// relevance (each card's model similarity to the query), each library's own order kept, every
// card once; ?lambda= sets the diversity of the pages (1: by relevance only).
TEST(ServerApi, MergedPagesInterleaveLibrariesByRelevance) {
  const fs::path copy = fs::temp_directory_path() / ("inspire-second-" + std::to_string(::getpid()) + ".inspire");
  fs::copy_file(server_test_library(), copy, fs::copy_options::overwrite_existing);
  ServerOptions o;
  o.libraries = {server_test_library(), copy};
  TestServer t(o);
  const std::string sid = t.new_session();
  upload_query(t, sid);
  const auto ev = stream(t, sid, "?lambda=1");
  ASSERT_FALSE(ev.empty());
  ASSERT_EQ(ev.back().first, "done") << ev.back().second.dump();
  std::map<std::string, std::vector<std::string>> ranked;  // library -> its page
  for (const auto& [e, d] : ev)
    if (e == "library-done")
      for (const auto& id : d["ranked"]) ranked[d["library"].get<std::string>()].push_back(id.get<std::string>());
  ASSERT_EQ(ranked.size(), 2u);
  std::map<std::string, float> relevance;  // "<library>|<id>" -> its model's similarity
  for (const json& sg : suggestions_of(ev)) relevance[sg["key"].get<std::string>()] = sg["retrieval_similarity"].get<float>();
  const json& merged = ev.back().second["merged"];
  std::size_t cards = 0;
  for (const auto& [lib, page] : ranked) cards += page.size();
  ASSERT_EQ(merged.size(), cards);
  std::map<std::string, std::size_t> next;
  const std::string first = merged[0]["library"].get<std::string>();
  std::size_t other_first = merged.size();  // where the other library's first card is
  for (std::size_t k = 0; k < merged.size(); ++k) {
    const std::string lib = merged[k]["library"].get<std::string>(), id = merged[k]["id"].get<std::string>();
    ASSERT_LT(next[lib], ranked[lib].size());
    EXPECT_EQ(id, ranked[lib][next[lib]]) << "each library's order is kept";
    // The card taken is at least as relevant as every other library's next card.
    for (const auto& [other, page] : ranked) {
      if (other != lib && next[other] < page.size()) {
        EXPECT_GE(relevance[lib + "|" + id], relevance[other + "|" + page[next[other]]]);
      }
    }
    ++next[lib];
    if (lib != first) other_first = std::min(other_first, k);
  }
  // The two libraries are the same models: the second one's best card is as relevant as the
  // first one's, so it comes before the first library's page is through, not after all of it.
  EXPECT_LT(other_first, ranked[first].size());
  fs::remove(copy);
}
