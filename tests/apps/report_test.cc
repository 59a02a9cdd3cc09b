// apps/report.h: the table from hand-made episodes (pooled rate and Wilson interval, per-seed mean and
// standard deviation, metrics, failed and pending cells, both success definitions), its Markdown and
// CSV text, the located errors of malformed results files, and the protocol's statistics (mean over
// seeds with a Student-t interval, paired differences, reference rows) rebuilt by WriteReport from an
// episodes.jsonl written here, against values computed by hand.
#include "apps/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/errors.h"
#include "core/format.h"
#include "core/paths.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;
using ::testing::Not;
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
  // The headline table says both definitions when given the other one.
  const std::string both = FormatTableMarkdown(once, {}, &at_end);
  EXPECT_THAT(both, HasSubstr("## Success (`success_once`), mean over training seeds"));
  EXPECT_THAT(both, HasSubstr("## Success (`success_at_end`), mean over training seeds"));
  EXPECT_THAT(both, HasSubstr("| push_t | 0.25 [0.00, 1.00] (2 seeds x 2) |"));  // at end: 1/2, 0/2
}

TEST(Report, TIntervalOverSeedsMatchesTheTable) {
  // t(0.975, 2) = 4.30265272974946 (a t table), t(0.975, 4) = 2.77644510519779.
  const SeedStats three = MeanAndTInterval({1.0, 0.75, 0.5});
  EXPECT_EQ(three.n, 3);
  EXPECT_DOUBLE_EQ(three.mean, 0.75);
  EXPECT_DOUBLE_EQ(three.sd, 0.25);
  EXPECT_NEAR(three.ci.lo, 0.75 - 4.30265272974946 * 0.25 / std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(three.ci.hi, 0.75 + 4.30265272974946 * 0.25 / std::sqrt(3.0), 1e-9);
  const SeedStats five = MeanAndTInterval({0.2, 0.4, 0.4, 0.6, 0.9});
  const double sd5 = std::sqrt((0.09 + 0.01 + 0.01 + 0.01 + 0.16) / 4.0);  // mean 0.5
  EXPECT_NEAR(five.sd, sd5, 1e-9);
  EXPECT_NEAR(five.ci.hi - five.mean, 2.77644510519779 * sd5 / std::sqrt(5.0), 1e-9);
  const SeedStats one = MeanAndTInterval({0.4});
  EXPECT_DOUBLE_EQ(one.mean, 0.4);
  EXPECT_TRUE(std::isnan(one.sd));
  EXPECT_TRUE(std::isnan(one.ci.lo));
  EXPECT_TRUE(std::isnan(MeanAndTInterval({}).mean));
}

// k successes out of 4 episodes on the evaluation seeds 100000..100003 (first k succeed); success at the
// end only for entry "a".
void AddCell(const std::string& task, const std::string& policy, const std::string& kind, uint64_t seed, int k,
             std::vector<BenchEpisode>* out, uint64_t first_eval_seed = 100000) {
  for (int i = 0; i < 4; ++i) {
    BenchEpisode e = Episode(policy, seed, i < k, i < k && policy == "a", 0.5);
    e.policy_kind = kind;
    e.record.policy = kind;
    e.record.task = task;
    e.record.seed = first_eval_seed + i;
    out->push_back(e);
  }
}

// lift_cube: a 4,3,2 of 4; b 2,2,1; push_t: a 3,1,2; b 1,1,1; noop (a reference row, seed 0 only) 0.
std::vector<BenchEpisode> HandEpisodes() {
  std::vector<BenchEpisode> out;
  const int a_lift[] = {4, 3, 2}, b_lift[] = {2, 2, 1}, a_push[] = {3, 1, 2}, b_push[] = {1, 1, 1};
  for (uint64_t s = 0; s < 3; ++s) AddCell("lift_cube", "a", "bc", s, a_lift[s], &out);
  for (uint64_t s = 0; s < 3; ++s) AddCell("lift_cube", "b", "bc", s, b_lift[s], &out);
  AddCell("lift_cube", "noop", "noop", 0, 0, &out);
  for (uint64_t s = 0; s < 3; ++s) AddCell("push_t", "a", "bc", s, a_push[s], &out);
  for (uint64_t s = 0; s < 3; ++s) AddCell("push_t", "b", "bc", s, b_push[s], &out);
  AddCell("push_t", "noop", "noop", 0, 0, &out);
  return out;
}

TEST(Report, PairedDifferencesPerTaskAndOverTasksByHand) {
  const ResultsTable t = BuildResultsTable(HandEpisodes(), {}, SuccessMetric::kSuccessOnce);
  const double t2 = 4.30265272974946;
  const std::vector<PairedDifference> d = PairedDifferences(t, {{"a", "b", {}}, {"a", "noop", {}}});
  ASSERT_EQ(d.size(), 6u);  // a - b: lift_cube, push_t, mean; a - noop: the same
  // a - b on lift_cube: 0.5, 0.25, 0.25 -> mean 1/3, sd sqrt(1/48).
  EXPECT_EQ(d[0].task, "lift_cube");
  EXPECT_EQ(d[0].diffs, (std::vector<double>{0.5, 0.25, 0.25}));
  EXPECT_NEAR(d[0].stats.mean, 1.0 / 3.0, 1e-9);
  EXPECT_NEAR(d[0].stats.ci.lo, 1.0 / 3.0 - t2 * std::sqrt(1.0 / 48.0) / std::sqrt(3.0), 1e-9);
  // push_t: 0.5, 0, 0.25.
  EXPECT_EQ(d[1].diffs, (std::vector<double>{0.5, 0.0, 0.25}));
  // The mean over the two tasks, seed by seed: 0.5, 0.125, 0.25 -> mean 7/24.
  EXPECT_EQ(d[2].task, "");
  EXPECT_EQ(d[2].tasks, (std::vector<std::string>{"lift_cube", "push_t"}));
  EXPECT_EQ(d[2].diffs, (std::vector<double>{0.5, 0.125, 0.25}));
  const double sd = std::sqrt((std::pow(0.5 - 7.0 / 24, 2) + std::pow(0.125 - 7.0 / 24, 2) +
                               std::pow(0.25 - 7.0 / 24, 2)) / 2.0);
  EXPECT_NEAR(d[2].stats.mean, 7.0 / 24.0, 1e-9);
  EXPECT_NEAR(d[2].stats.sd, sd, 1e-9);
  EXPECT_NEAR(d[2].stats.ci.hi, 7.0 / 24.0 + t2 * sd / std::sqrt(3.0), 1e-9);
  // The reference row's single run is paired with every seed of a.
  EXPECT_EQ(d[3].b, "noop");
  EXPECT_EQ(d[3].seeds, (std::vector<uint64_t>{0, 1, 2}));
  EXPECT_EQ(d[3].diffs, (std::vector<double>{1.0, 0.75, 0.5}));
}

TEST(Report, PairedDifferencesLeaveOutSeedsOnOtherEvaluationSeeds) {
  std::vector<BenchEpisode> episodes;
  AddCell("lift_cube", "a", "bc", 0, 4, &episodes);
  AddCell("lift_cube", "a", "bc", 1, 3, &episodes);
  AddCell("lift_cube", "b", "bc", 0, 2, &episodes);
  AddCell("lift_cube", "b", "bc", 1, 2, &episodes, 200000);  // not the same test seeds
  const ResultsTable t = BuildResultsTable(episodes, {}, SuccessMetric::kSuccessOnce);
  const std::vector<PairedDifference> d = PairedDifferences(t, {{"a", "b", {}}});
  ASSERT_EQ(d.size(), 1u);  // one task: no average row
  EXPECT_EQ(d[0].seeds, std::vector<uint64_t>{0});
  EXPECT_EQ(d[0].note, "seed 1 on other evaluation seeds");
  EXPECT_EQ(d[0].stats.n, 1);
  EXPECT_TRUE(std::isnan(d[0].stats.ci.lo));  // one seed: no interval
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
  // mean 0.5, sd sqrt(0.5), t(0.975, 1) = 12.706: [-5.85, 6.85], clipped.
  EXPECT_THAT(md, HasSubstr("| push_t | 0.50 [0.00, 1.00] (2 seeds x 2) | pending |"));
  EXPECT_THAT(md, HasSubstr("| push_t | coverage | 0.333 (max 0.833) | - |"));
  EXPECT_THAT(md, HasSubstr("- `push_t/state/r/seed0`: training: diverged / at step 3"));
  EXPECT_THAT(md, HasSubstr("Checkpoint: the last (test seeds; nothing is selected on test seeds)"));
  // A tuning run (eval_split: validation) says so in the header and in every table's rule line.
  ResultsTable tuning = t;
  tuning.eval_split = h.eval_split = EvalSplit::kValidation;
  const std::string tuned = FormatTableMarkdown(tuning, h);
  EXPECT_THAT(tuned, HasSubstr("- Evaluation seeds: the tasks' **validation** range"));
  EXPECT_THAT(tuned, HasSubstr("Checkpoint: the last (validation seeds: a tuning run, which never evaluates test"));
  EXPECT_THAT(tuned, Not(HasSubstr("(test seeds;")));
  const std::string csv = FormatTableCsv(t);
  EXPECT_THAT(csv, StartsWith("task,bc (state) success,bc (state) ci_lo,"));
  EXPECT_THAT(csv, HasSubstr("push_t,0.5,"));
}

class ReportFilesTest : public testing::ScratchDirTest {};

TEST_F(ReportFilesTest, ReportRebuildsTheProtocolTablesFromEpisodesJsonl) {
  std::string text;
  for (const BenchEpisode& e : HandEpisodes()) text += DumpJson(BenchEpisodeToJson(e)) + "\n";
  std::ofstream(Path("episodes.jsonl")) << text;
  std::ofstream(Path("suite.yaml")) << "name: hand\ntasks: [{task: lift_cube}, {task: push_t}]\nseeds: [0, 1, 2]\n"
                                       "policies: [{name: a, policy: bc}, {name: b, policy: bc}, {name: noop}]\n"
                                       "comparisons: [{a: a, b: b}, {a: a, b: noop}]\n";
  WriteReport(DirName(Path("episodes.jsonl")));
  const std::string md = ReadFile(Path("table.md"));
  // lift_cube a: 1, 0.75, 0.5 -> 0.75 +- 4.303 * 0.25 / sqrt(3) = [0.13, 1.37]; b: 0.5, 0.5, 0.25 -> 0.42
  // [0.06, 0.78].
  EXPECT_THAT(md, HasSubstr("| lift_cube | 0.75 [0.13, 1.00] (3 seeds x 4) | 0.42 [0.06, 0.78] (3 seeds x 4) | "
                            "0.00 (reference, 1 run x 4) |"));
  // At the end only a succeeds: its rates, b 0.
  EXPECT_THAT(md, HasSubstr("## Success (`success_at_end`), mean over training seeds"));
  EXPECT_THAT(md, HasSubstr("| lift_cube | 0.75 [0.13, 1.00] (3 seeds x 4) | 0.00 [0.00, 0.00] (3 seeds x 4) |"));
  EXPECT_THAT(md, HasSubstr("## Paired differences"));
  EXPECT_THAT(md, HasSubstr("| a - b | state | lift_cube | +0.33 [-0.03, +0.69] | 3 |  |"));
  // 7/24 = 0.29; sd 0.1909: +- 0.474.
  EXPECT_THAT(md, HasSubstr("| a - b | state | **mean over 2 tasks** | +0.29 [-0.18, +0.77] | 3 |  |"));
  EXPECT_THAT(md, HasSubstr("| a - noop | state | lift_cube | +0.75 [+0.13, +1.37] | 3 |  |"));
  // The same comparisons at the end of the episode, where b never succeeds: a's own rates.
  const std::size_t at_end = md.find("## Paired differences (`success_at_end`)");
  ASSERT_NE(at_end, std::string::npos) << md;
  EXPECT_THAT(md.substr(at_end), HasSubstr("| a - b | state | lift_cube | +0.75 [+0.13, +1.37] | 3 |  |"));
  EXPECT_THAT(md.substr(0, at_end), Not(HasSubstr("| a - b | state | lift_cube | +0.75")));
  EXPECT_THAT(md, HasSubstr("(docs/protocol.md)"));
  const std::string csv = ReadFile(Path("table.csv"));
  EXPECT_THAT(csv, HasSubstr("a (state) seed_mean,a (state) seed_t_lo,a (state) seed_t_hi,a (state) seeds,"
                             "a (state) success_at_end seed_mean,"));
}

// Rules 2 and 3: curves/ and the validation column from the cells' train_log.jsonl (written here), the
// column's numbers by hand.
TEST_F(ReportFilesTest, LearningCurvesAndTheValidationColumnFromTrainLogs) {
  std::string text;
  for (const BenchEpisode& e : HandEpisodes()) text += DumpJson(BenchEpisodeToJson(e)) + "\n";
  std::ofstream(Path("episodes.jsonl")) << text;
  std::ofstream(Path("suite.yaml")) << "name: hand\ntasks: [{task: lift_cube}, {task: push_t}]\nseeds: [0, 1, 2]\n"
                                       "validation_mean_last: 2\n"
                                       "policies: [{name: a, policy: bc}, {name: b, policy: bc}, {name: noop}]\n";
  // lift_cube / a: success_once at steps 10, 20, 30 per seed; the last two average to 0.5, 0.7, 0.4.
  const std::vector<std::vector<double>> success = {{0.2, 0.4, 0.6}, {0.0, 0.6, 0.8}, {0.4, 0.2, 0.6}};
  for (int seed = 0; seed < 3; ++seed) {
    const std::string dir = DirName(Path("episodes.jsonl")) + "/cells/lift_cube/state/a/seed" + std::to_string(seed) +
                            "/checkpoint";
    std::filesystem::create_directories(dir);
    std::ofstream log(dir + "/train_log.jsonl");
    for (int i = 0; i < 3; ++i) {
      const int step = 10 * (i + 1);
      log << "{\"step\":" << step << ",\"train_loss\":" << 1.0 / step << ",\"lr\":0.001,\"grad_norm\":1}\n";
      log << "{\"step\":" << step << ",\"validation_eval\":{\"episodes\":5,\"success_once\":" << success[seed][i]
          << ",\"success_at_end\":0,\"metrics\":{\"lift_height_m\":0.01}},\"train_s\":" << step / 10
          << ",\"wall_s\":" << 1.5 * step / 10 << ",\"eval_s\":0.5}\n";
    }
  }
  WriteReport(DirName(Path("episodes.jsonl")));
  const std::string md = ReadFile(Path("table.md"));
  // mean 1.6 / 3 = 0.53, sd 0.1528, 4.303 * 0.1528 / sqrt(3) = 0.38: [0.15, 0.91]. b has no logs: empty.
  EXPECT_THAT(md, HasSubstr("| task | a (state) | validation, last 2 | b (state) | noop (state) |"));
  EXPECT_THAT(md, HasSubstr("| lift_cube | 0.75 [0.13, 1.00] (3 seeds x 4) | 0.53 [0.15, 0.91] (3 seeds) | 0.42 "));
  EXPECT_THAT(md, HasSubstr("`validation, last 2`: the mean over training seeds of each seed's mean success over its "
                            "last 2 evaluations during training on validation seeds"));
  EXPECT_THAT(md, HasSubstr("Checkpoint: the last (test seeds; nothing is selected on test seeds); `validation`"));
  // success_at_end is 0 at every evaluation.
  EXPECT_THAT(md, HasSubstr("| lift_cube | 0.75 [0.13, 1.00] (3 seeds x 4) | 0.00 [0.00, 0.00] (3 seeds) |"));
  const std::string csv = ReadFile(Path("table.csv"));
  EXPECT_THAT(csv, HasSubstr("a (state) seeds,a (state) val_last_mean,a (state) val_last_t_lo,"));
  EXPECT_THAT(csv, HasSubstr(",3,0.5333333333333333,"));
  const std::string curves = ReadFile(Path("curves/curves.csv"));
  EXPECT_THAT(curves, StartsWith("task,obs,policy,train_seed,step,train_s,wall_s,episodes,success_once,success_at_end,"
                                 "lift_height_m\nlift_cube,state,a,0,10,1,1.5,5,0.2,0,0.01\n"));
  EXPECT_THAT(curves, HasSubstr("lift_cube,state,a,2,30,3,4.5,5,0.6,0,0.01\n"));
  EXPECT_TRUE(FileExists(Path("curves/lift_cube_state_a.png")));
  EXPECT_FALSE(FileExists(Path("curves/lift_cube_state_b.png")));
  // A malformed evaluation line is located.
  std::ofstream(DirName(Path("episodes.jsonl")) + "/cells/lift_cube/state/a/seed1/checkpoint/train_log.jsonl")
      << "{\"step\":10,\"validation_eval\":{\"episodes\":5}}\n";
  EXPECT_THAT(ErrorOf<DataError>([&] { WriteReport(DirName(Path("episodes.jsonl"))); }),
              HasSubstr("seed1/checkpoint/train_log.jsonl:1: not a train_log.jsonl line"));
}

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
