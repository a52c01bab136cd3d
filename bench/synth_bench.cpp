// Speed of the synthetic dataset generator and of the rules checker, one core.
//   build/bench/bench_synth --benchmark_filter=Synth
// items_per_second = rooms per second.
#include <benchmark/benchmark.h>

#include <string>

#include "layout/room_type.h"
#include "synth/rules.h"
#include "synth/synth.h"

namespace {

void BM_SynthRoom(benchmark::State& state, const std::string& type) {
  const cofs::RoomType& rt = cofs::room_type(type);
  uint64_t i = 0;
  for (auto _ : state) {
    cofs::Layout l = cofs::synth_room(rt, 1, i++);
    benchmark::DoNotOptimize(l.objects.data());
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_CheckLayout(benchmark::State& state, const std::string& type) {
  const auto rooms = cofs::synth_rooms(cofs::room_type(type), 1, 256, 1);
  size_t i = 0;
  for (auto _ : state) {
    const cofs::RuleReport r = cofs::check_layout(rooms[i++ % rooms.size()]);
    benchmark::DoNotOptimize(r.rules_checked);
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK_CAPTURE(BM_SynthRoom, bedroom, std::string("bedroom"));
BENCHMARK_CAPTURE(BM_SynthRoom, livingroom, std::string("livingroom"));
BENCHMARK_CAPTURE(BM_SynthRoom, diningroom, std::string("diningroom"));
BENCHMARK_CAPTURE(BM_SynthRoom, library, std::string("library"));
BENCHMARK_CAPTURE(BM_CheckLayout, bedroom, std::string("bedroom"));
BENCHMARK_CAPTURE(BM_CheckLayout, livingroom, std::string("livingroom"));

}  // namespace

BENCHMARK_MAIN();
