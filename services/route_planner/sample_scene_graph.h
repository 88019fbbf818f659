// Test support: the scene graph of the sample building (sim/scenes/sample_building.ifc), ingested once per
// test binary with the BIM library. Needs SITENAV_SAMPLE_BUILDING defined to the file's path.
//
//   const SceneRouteGraph& graph = SampleRouteGraph();
//   graph.Plan(query) ...
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_SAMPLE_SCENE_GRAPH_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_SAMPLE_SCENE_GRAPH_H_

#include "common/file.h"
#include "gtest/gtest.h"
#include "services/bim_ingest/ingest.h"
#include "services/route_planner/scene_routes.h"

namespace sitenav::planner {

inline const v1::SceneGraph& SampleSceneGraph() {
  static const v1::SceneGraph* graph = [] {
    v1::IngestOptions options;
    options.set_skip_floor_plans(true);
    options.set_skip_world_mesh(true);
    auto ingested = bim::IngestIfc(*ReadFile(SITENAV_SAMPLE_BUILDING), "sample_building.ifc", options);
    EXPECT_TRUE(ingested.ok()) << ingested.status();
    return new v1::SceneGraph(ingested.ok() ? ingested->scene_graph : v1::SceneGraph());
  }();
  return *graph;
}

inline const SceneRouteGraph& SampleRouteGraph() {
  static const SceneRouteGraph* graph = new SceneRouteGraph(*SceneRouteGraph::Build(SampleSceneGraph()));
  return *graph;
}

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_SAMPLE_SCENE_GRAPH_H_
