// Reading every usable model's global signatures from a library, as search loads them: the
// one definition of "the models a library serves", shared by LibraryIndex::load and the
// neighbourhood graph stored at index time (library/stored_graph.h), so both see one set.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "descriptors/panorama.h"
#include "library/store.h"

namespace inspire {

// A model a loaded library leaves out because its stored data failed its check.
struct DamagedModel {
  std::string path;     // the model's source file
  std::string message;  // one line naming the library, the model and what is damaged
};

// The usable models of a library and their signatures, in id order.
struct LibrarySignatures {
  std::vector<ModelRecord> records;         // models with readable d3 and d2 signatures
  std::vector<Signature> d3, d2;            // their signatures, one per record
  std::vector<Panorama> panorama;           // their panoramas, one per record (empty: none stored)
  std::vector<std::uint64_t> d3_checksums;  // signature_checksum of each stored d3 blob, mixed
                                            // with that of its panorama blob when it has one
                                            // (what the fused similarity is made of)
  std::vector<DamagedModel> damaged;        // models left out for a damaged signature
};

// Reads the d3, d2 and panorama blobs of every model of `store` (and, when `keep` is given, for which
// keep(record) is true; it is called only for models whose signatures are readable). A model
// without d3 and d2 is left out (not analyzed yet); one whose blob fails its check is left out
// and listed in `damaged`. Throws InputError when the library cannot be read.
LibrarySignatures read_library_signatures(const LibraryStore& store,
                                          const std::function<bool(const ModelRecord&)>& keep = {});

// A 64-bit checksum of a blob's bytes (not cryptographic; tells one stored signature from
// another). Pure.
std::uint64_t signature_checksum(const std::uint8_t* data, std::size_t size);

}  // namespace inspire
