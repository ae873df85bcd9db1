// The retrieval similarity of two shapes from their global descriptors, and a scan index over
// a library's: the weighted mean of the D3 pyramid match (descriptors/d3.h), the D2 match
// (descriptors/d2.h) and the panorama similarity exp(-L1 distance / panorama_scale)
// (descriptors/panorama.h). Late fusion of per-descriptor similarities, as PANORAMA fuses its
// parts (Papadakis et al. 2010, section 4.3); not in the InspireMe paper, which ranks by D3
// alone. Weights chosen on one half of the broad collection and checked on the other:
// docs/experiments/descriptors.md#fusion.
#pragma once

#include <memory>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "descriptors/panorama.h"

namespace inspire {

struct FusionOptions {
  float d3_weight = 1.0f;        // weight of the D3 similarity (>= 0)
  float d2_weight = 0.0f;        // weight of the D2 similarity (>= 0; 0.5 measured no better)
  float panorama_weight = 2.0f;  // weight of the panorama similarity (>= 0); used only when
                                 // every model and the query have a panorama
  float panorama_scale = 15.6f;  // panorama similarity = exp(-L1 distance / panorama_scale), > 0:
                                 // the median distance of the broad collection's model pairs
                                 // at the default PanoramaOptions
};

// Throws InputError for a negative or non-finite weight, all weights zero, or a bad scale.
void check_fusion_options(const FusionOptions& options);

// Signatures of many models in contiguous scan indices (build once, query many). add() and
// commit() are not thread-safe; the scans after commit() are const and safe from several
// threads at once.
class GlobalIndex {
 public:
  explicit GlobalIndex(const FusionOptions& options = {});
  ~GlobalIndex();
  GlobalIndex(GlobalIndex&&) noexcept;
  GlobalIndex& operator=(GlobalIndex&&) noexcept;

  // Appends one model's signatures (panorama may be empty: then the index does not fuse).
  // Throws InputError when a signature is not compatible with the first model's.
  void add(const Signature& d3, const Signature& d2, const Panorama& panorama);
  void commit();
  int size() const;
  const FusionOptions& options() const;
  // Whether scan() fuses: every model has a panorama and the panorama or D2 weight is > 0.
  bool fuses() const;
  // Bytes held per descriptor: D3, D2, panorama.
  std::size_t d3_bytes() const;
  std::size_t d2_bytes() const;
  std::size_t panorama_bytes() const;

  // The fused similarity of a query to every model, in id order (in [0, 1]); D3 alone when
  // the index does not fuse or the query has no panorama (then the panorama weight is 0).
  std::vector<float> scan(const Signature& d3, const Signature& d2, const Panorama& panorama) const;
  // One descriptor's similarities alone.
  std::vector<float> scan_d3(const Signature& d3) const;
  std::vector<float> scan_d2(const Signature& d2) const;
  // Throws InputError when the index holds no panoramas.
  std::vector<float> scan_panorama(const Panorama& panorama) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
