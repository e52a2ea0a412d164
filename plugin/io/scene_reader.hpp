#pragma once
/// @file Internal to the scene parser (not installed): the YAML reader every scene section uses (mappings with
/// checked keys, typed values, "FILE:LINE:COLUMN: FIELD: what" errors) and the readers of the sections, one file each.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "organbem/detail/range_error.hpp"
#include "organbem/scene.hpp"

namespace organbem::scene_io {

/// A key of a mapping and its value.
struct Entry {
  YAML::Node key;
  YAML::Node value;
};

/// The checked keys of one mapping, by name.
using Fields = std::map<std::string, Entry>;

std::string join(const std::vector<std::string>& names);
std::string child_path(const std::string& parent, const std::string& key);
std::string index_path(const std::string& parent, std::size_t index);
/// How a node looks, for "expected X, got Y" messages.
std::string describe(const YAML::Node& node);
std::string format_g(double value);

/// Reads YAML values of one scene file; every error names the file, line and column and the field's path.
class Reader {
 public:
  explicit Reader(const std::filesystem::path& file) : file_(file), dir_(file.parent_path()) {}

  const std::filesystem::path& file() const { return file_; }
  const std::filesystem::path& dir() const { return dir_; }

  /// "FILE:LINE:COLUMN" (just FILE for a null mark).
  std::string where(const YAML::Mark& mark) const;
  /// Throws Error "FILE:LINE:COLUMN: PATH: what".
  [[noreturn]] void fail(const YAML::Mark& mark, const std::string& path, const std::string& what) const;

  /// Checks a mapping: only `allowed` keys (reserved ones get "not supported yet"), no duplicates.
  Fields fields(const YAML::Node& node, const std::string& path, const std::vector<std::string>& allowed,
                const std::vector<std::string>& reserved = {}) const;
  const Entry& require(const Fields& f, const std::string& name, const YAML::Node& parent,
                       const std::string& path) const;

  double number(const YAML::Node& node, const std::string& path) const;  ///< finite
  int integer(const YAML::Node& node, const std::string& path) const;
  std::string string_value(const YAML::Node& node, const std::string& path) const;  ///< non-empty
  Eigen::Vector3d vec3(const YAML::Node& node, const std::string& path) const;
  bool boolean(const YAML::Node& node, const std::string& path) const;
  /// Errors "expected a non-empty list of WHAT, got ..." unless `node` is a list with an item.
  void non_empty_list(const YAML::Node& node, const std::string& path, const std::string& what) const;
  /// f(item, its path "path[i]", i) for every item of `node`, a non-empty list (else fails as non_empty_list).
  template <typename F>
  void each_item(const YAML::Node& node, const std::string& path, const std::string& what, F&& f) const {
    non_empty_list(node, path, what);
    for (std::size_t i = 0; i < node.size(); ++i) f(node[i], index_path(path, i), i);
  }
  double positive(const YAML::Node& node, const std::string& path, const char* unit) const;

  /// A path relative to the scene file's folder.
  std::filesystem::path resolve(const std::string& relative) const {
    return (dir_ / std::filesystem::path(relative)).lexically_normal();
  }

  /// Runs a library validator on values read from the mapping `node` (at `path`). A RangeError on a field
  /// `prefix` + REST (REST: "key", "key[i]", "key.sub"...) is reported at that value of `node`, in the file's words:
  /// "FILE:LINE:COLUMN: PATH.REST: RULE, got 'TEXT'" (no "got" for a list or mapping); any other Error at `node`.
  template <class Validate>
  void validated(const YAML::Node& node, const std::string& path, const std::string& prefix, Validate&& validate) const {
    try {
      validate();
    } catch (const RangeError& e) {
      range_failure(e, node, path, prefix);
    } catch (const Error& e) {
      other_failure(e, node, path);
    }
  }

  /// The same for a validator of the one value `value` (at `path`): its RangeError's rule is reported there.
  template <class Validate>
  void validated_value(const YAML::Node& value, const std::string& path, Validate&& validate) const {
    try {
      validate();
    } catch (const RangeError& e) {
      fail(value.Mark(), path, e.rule() + (value.IsScalar() ? ", got " + describe(value) : std::string()));
    } catch (const Error& e) {
      other_failure(e, value, path);
    }
  }

 private:
  [[noreturn]] void range_failure(const RangeError& e, const YAML::Node& node, const std::string& path,
                                  const std::string& prefix) const;
  [[noreturn]] void other_failure(const Error& e, const YAML::Node& node, const std::string& path) const;

  std::filesystem::path file_;
  std::filesystem::path dir_;
};

/// The `name` of item i of list `list` (e.g. "instruments"): usable as a folder name and not used before in the
/// list (`names` collects them).
std::string unique_name(const Reader& r, const Fields& f, const YAML::Node& item, const std::string& path,
                        const char* list, const char* kind, std::size_t i, std::map<std::string, std::size_t>& names);
/// `cache` with `.NAME` before its extension (SCENE.NAME.obemcache: one cache per variant or organ).
std::filesystem::path named_cache(const std::filesystem::path& cache, const std::string& name);
/// Letters, digits, '_', '-', '.'; not starting with '.' or '-'; at most 100 characters.
bool good_folder_name(const std::string& name);

// --- regions (scene_region.cpp) -------------------------------------------------------------------------------------
/// A region: one selector mapping, or a list of them (their union); vertex lists are checked against `mesh`.
Region read_region(const Reader& r, const YAML::Node& node, const std::string& path, const SurfaceMesh& mesh);
/// Errors if the region (each element of a list) selects no vertex of `mesh`; returns the #V flags.
std::vector<char> vertices_of(const Reader& r, const Region& region, const YAML::Node& node, const std::string& path,
                              const SurfaceMesh& mesh);
/// Errors if the region (each element of a list) selects no triangle of `mesh`; returns the #F flags.
std::vector<char> triangles_of(const Reader& r, const Region& region, const YAML::Node& node, const std::string& path,
                               const SurfaceMesh& mesh);
/// True if a `vertices:` selector appears anywhere in the region.
bool has_vertex_list(const YAML::Node& node);

// --- the sections, in the order parse_scene reads them ----------------------------------------------------------------
/// The organ mesh's file scale and, for organ.mesh.remesh, the input as read (the default visual mesh).
struct OrganMesh {
  double scale = 1.0;
  std::optional<SurfaceMesh> remeshed_input;
};
void read_cache(const Reader& r, const YAML::Node& node, Scene& scene);             ///< `cache:` (scene_bem.cpp)
/// `AT.mesh` (AT: "organ" or "organs[i]") with its options `mesh_scale` and `allow_self_intersection` (null when
/// absent) into `organ`; repairs and size warnings go to `warnings` (scene_mesh.cpp).
OrganMesh read_mesh(const Reader& r, const YAML::Node& node, const YAML::Node* scale_node,
                    const YAML::Node* allow_node, const std::string& at, SceneOrgan& organ,
                    std::vector<std::string>& warnings);
Material read_material(const Reader& r, const YAML::Node& node, const std::string& path, const Material& base,
                       bool require_all);                                             ///< (scene_organ.cpp)
/// One organ mapping at `at` ("organ", or "organs[i]" with its `name` and `restoring` keys when `listed`); `key` is
/// where an error about the whole organ points (scene_organ.cpp).
void read_organ(const Reader& r, const YAML::Node& key, const YAML::Node& node, const std::string& at, bool listed,
                SceneOrgan& organ, std::vector<std::string>& warnings);
/// `organs:` (a non-empty list of uniquely named organs) into scene.organs, each with the scene's cache file
/// suffixed by its name (scene_organ.cpp).
void read_organs(const Reader& r, const YAML::Node& node, Scene& scene);
void read_loads(const Reader& r, const YAML::Node& node, Scene& scene);             ///< `loads:` (scene_loads.cpp)
void read_bem(const Reader& r, const YAML::Node& node, Scene& scene);               ///< `bem:` (scene_bem.cpp)
void read_instruments(const Reader& r, const YAML::Node& node, Scene& scene);       ///< (scene_instruments.cpp)
/// `restoring:` at `path` (scene_simulation.cpp).
void read_restoring(const Reader& r, const YAML::Node& node, const std::string& path,
                    std::optional<RestoringOptions>& out);
void read_simulation(const Reader& r, const YAML::Node& node, Scene& scene);        ///< (scene_simulation.cpp)
void read_output(const Reader& r, const YAML::Node& node, Scene& scene);            ///< (scene_output.cpp)
void read_variants(const Reader& r, const YAML::Node& node, Scene& scene);          ///< (scene_organ.cpp)
/// The default duration and the step-count bounds, with snapshots within the run (scene_simulation.cpp).
void finish_simulation(const Reader& r, const Fields& top, Scene& scene);
void read_haptics(const Reader& r, const YAML::Node& node, Scene& scene);           ///< (scene_simulation.cpp)

}  // namespace organbem::scene_io
