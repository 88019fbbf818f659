// Proto forms of an ingested building (proto/sitenav/v1/bim.proto): the building model with its
// Type-Floor-ID codes, the heterogeneous scene graph and the world mesh's description, and the JSON
// files building.json / scene_graph.json (the protos' JSON mapping, proto field names).
//
//   v1::Building building = BuildingProto(model, graph, source);       // view FULL
//   v1::SceneGraph scene = SceneGraphProto(model, graph, source.building_id);
//   std::string json = ProtoJson(building);
//
// The library's structs stay free of protos; this is the one place they meet.
#ifndef SITENAV_SERVICES_BIM_INGEST_BUILDING_PROTO_H_
#define SITENAV_SERVICES_BIM_INGEST_BUILDING_PROTO_H_

#include <cstdint>
#include <string>

#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"
#include "sitenav/v1/bim.pb.h"

namespace google::protobuf {
class Message;
}  // namespace google::protobuf

namespace sitenav {
struct WorldMesh;
}  // namespace sitenav

namespace sitenav::bim {

// What the building model does not know about itself: where it came from.
struct BuildingSource {
  std::string building_id;           // lower-case hex SHA-256 of the file
  std::string file_name;             // base name, informational
  uint64_t size_bytes = 0;
  std::string authoring_application; // StepFile::authoring_application()
  std::string display_name;          // empty: the IFC project's name, else the file name
  double ingest_time_unix_s = 0.0;
};

// The whole building (view FULL): stats, storeys, spaces, doors and open passages, windows, columns,
// walls, slabs, stairs, bounds and warnings.
v1::Building BuildingProto(const BuildingModel& model, const SceneGraph& graph, const BuildingSource& source);

// `full` without its large repeated parts (view BASIC: identity, stats, storeys, bounds, warnings).
v1::Building BasicView(const v1::Building& full);

v1::SceneGraph SceneGraphProto(const BuildingModel& model, const SceneGraph& graph, const std::string& building_id);

// The description of a world mesh and its GLB bytes.
v1::WorldMeshInfo WorldMeshInfoProto(const WorldMesh& mesh, const std::string& glb, const std::string& building_id);

// Pretty-printed JSON with proto field names, ending in a newline.
std::string ProtoJson(const google::protobuf::Message& message);

}  // namespace sitenav::bim

#endif  // SITENAV_SERVICES_BIM_INGEST_BUILDING_PROTO_H_
