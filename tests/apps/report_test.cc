// apps/report.h: the table from hand-made episodes (pooled rate and Wilson interval, per-seed mean and
// standard deviation, metrics, failed and pending cells, both success definitions), its Markdown and
// CSV text, and the located errors of malformed results files.
#include "apps/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/errors.h"
#include "core/format.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;
using ::testing::StartsWith;

BenchEpisode Episode(const std::string& policy, uint64_t train_seed, bool once, bool at_end,
                     double coverage) {
  BenchEpisode e;
  e.policy = policy;
  e.policy_kind = "bc";
  e.train_seed = train_seed;
  e.record.task = "push_t";
  e.record.obs = "state";
  e.record.policy = "bc";
  e.record.success_once = once;
  e.record.success_at_end = at_end;
  e.record.metrics["coverage"] = coverage;
  e.record.max_metrics["coverage"] = coverage + 0.5;
  e.record.steps = 10;
  return e;
}

// bc: seed 0 succeeds 2/2 (once) and 1/2 (at the end), seed 1 0/2; one metric unmeasured.
std::vector<BenchEpisode> Episodes() {
  return {Episode("bc", 0, true, true, 0.25), Episode("bc", 0, true, false, 0.5),
          Episode("bc", 1, false, false, 0.25), Episode("bc", 1, false, false, kNaN)};
}

TEST(Report, PoolsEpisodesAndSeedsUnderEitherSuccessDefinition) {
  const ResultsTable once = BuildResultsTable(Episodes(), {}, SuccessMetric::kSuccessOnce);
  ASSERT_EQ(once.tasks, std::vector<std::string>{"push_t"});
  ASSERT_EQ(once.columns.size(), 1u);
  const TableEntry& e = once.entries.at({"push_t", 0});
  EXPECT_EQ(e.episodes, 4);
  EXPECT_EQ(e.successes, 2);
  EXPECT_EQ(e.cells, 2);  // without cells.jsonl: the seeds seen
  EXPECT_EQ(e.seed_rates, (std::vector<double>{1.0, 0.0}));
  EXPECT_DOUBLE_EQ(e.seed_mean, 0.5);
  EXPECT_DOUBLE_EQ(e.seed_std, std::sqrt(0.5));
  EXPECT_DOUBLE_EQ(e.mean_metrics.at("coverage"), 1.0 / 3.0);  // over the measured episodes
  EXPECT_DOUBLE_EQ(e.mean_max_metrics.at("coverage"), 0.5 + 1.0 / 3.0);
  EXPECT_EQ(FormatRate(e), "0.50 [0.15, 0.85]");
  const ResultsTable at_end = BuildResultsTable(Episodes(), {}, SuccessMetric::kSuccessAtEnd);
  EXPECT_EQ(at_end.entries.at({"push_t", 0}).successes, 1);
  EXPECT_THAT(FormatTableMarkdown(at_end, {}), HasSubstr("Success: `success_at_end`"));
}

TEST(Report, MarkdownAndCsvStateTheRulesAndTheFailedCells) {
  std::vector<CellStatus> cells = {
      {"push_t/state/bc/seed0", "push_t", "state", "bc", "bc", 0, CellState::kOk, ""},
      {"push_t/state/bc/seed1", "push_t", "state", "bc", "bc", 1, CellState::kOk, ""},
      {"push_t/state/r/seed0", "push_t", "state", "r", "residual", 0, CellState::kFailed,
       "training: diverged\nat step 3"},
      {"push_t/state/r/seed1", "push_t", "state", "r", "residual", 1, CellState::kPending, ""}};
  const ResultsTable t = BuildResultsTable(Episodes(), cells, SuccessMetric::kSuccessOnce);
  EXPECT_EQ(t.planned_cells, 4);
  EXPECT_EQ(t.pending_cells, 1);
  ReportHeader h;
  h.suite = "tiny";
  const std::string md = FormatTableMarkdown(t, h);
  EXPECT_THAT(md, StartsWith("# Results of suite `tiny`"));
  EXPECT_THAT(md, HasSubstr("- Checkpoint: `last`"));
  EXPECT_THAT(md, HasSubstr("**Partial**: 3 of 4 cells finished."));
  EXPECT_THAT(md, HasSubstr("| push_t | 0.50 [0.15, 0.85] | pending |"));
  EXPECT_THAT(md, HasSubstr("| push_t | 0.50 ± 0.71 (2 seeds x 2) |"));
  EXPECT_THAT(md, HasSubstr("| push_t | coverage | 0.333 (max 0.833) | - |"));
  EXPECT_THAT(md, HasSubstr("- `push_t/state/r/seed0`: training: diverged / at step 3"));
  const std::string csv = FormatTableCsv(t);
  EXPECT_THAT(csv, StartsWith("task,bc (state) success,bc (state) ci_lo,"));
  EXPECT_THAT(csv, HasSubstr("push_t,0.5,"));
}

class ReportFilesTest : public testing::ScratchDirTest {};

TEST_F(ReportFilesTest, ResultsFilesRoundTripAndBadLinesAreLocated) {
  const CellStatus s{"a/state/bc/seed0", "a", "state", "bc", "bc", 0, CellState::kFailed, "boom"};
  const CellStatus back = CellStatusFromJson(CellStatusToJson(s));
  EXPECT_EQ(back.status, CellState::kFailed);
  EXPECT_EQ(back.error, "boom");
  EXPECT_EQ(DumpJson(CellStatusToJson(back)), DumpJson(CellStatusToJson(s)));
  const BenchEpisode e = Episodes()[3];
  const std::string line = DumpJson(BenchEpisodeToJson(e));
  EXPECT_THAT(
      line, StartsWith(R"({"task":"push_t","obs":"state","policy":"bc","policy_kind":"bc","train_seed":1,)"));
  EXPECT_THAT(line, HasSubstr(R"("coverage":null,"max_coverage":null,"steps":10,)"));
  EXPECT_EQ(DumpJson(BenchEpisodeToJson(BenchEpisodeFromJson(ParseJson(line)))), line);

  std::ofstream(Path("cells.jsonl"))
      << DumpJson(CellStatusToJson(s)) << "\n"
      << R"({"cell":"x","task":"a","obs":"state","policy":"bc","policy_kind":"bc",)"
      << R"("train_seed":0,"status":"done","error":null})"
      << "\n";
  EXPECT_THAT(
      ErrorOf<DataError>([&] { ReadCellStatuses(Path("cells.jsonl")); }),
      StartsWith(Path("cells.jsonl") + ":2: not a cell status: status must be one of ok, failed, pending, "
                                       "not \"done\""));
  std::ofstream(Path("episodes.jsonl")) << line << "\n"
                                        << R"({"task":"push_t"})"
                                        << "\n";
  EXPECT_THAT(ErrorOf<DataError>([&] { ReadBenchEpisodes(Path("episodes.jsonl")); }),
              StartsWith(Path("episodes.jsonl") + ":2: not a benchmark episode: key 'policy' not found"));
  EXPECT_THAT(ErrorOf<DataError>([&] { WriteReport(Path("none")); }),
              HasSubstr("no episodes.jsonl: is this the output directory of `difftop bench`?"));
}

}  // namespace
}  // namespace difftop
