// run_program / run_gnuplot: external programs get an argument vector, never a shell (issue 11, class 2).
#include <gtest/gtest.h>

#include "../test_support.hpp"

#include <filesystem>
#include <string>

#include "organbem/subprocess.hpp"

namespace organbem {
namespace {
namespace fs = std::filesystem;
using testing_support::read_text;

// Text that a shell would execute if it ever saw it: quotes closed, command separators, substitutions.
const std::string kHostile = "x'; touch PWNED_a; echo '$(touch PWNED_b)`touch PWNED_c`\"; touch PWNED_d #";

class Subprocess : public testing_support::FolderTest {
 protected:
  bool pwned() const {
    for (const char* f : {"PWNED_a", "PWNED_b", "PWNED_c", "PWNED_d"})
      if (fs::exists(dir_ / f) || fs::exists(dir_ / kHostile / f) || fs::exists(fs::path(f))) return true;
    return false;
  }
};

TEST_F(Subprocess, ArgumentsReachTheProgramVerbatim) {
  // printf prints its format verbatim when it has no % or backslash: the hostile text must come back unchanged.
  const ProgramResult r = run_program({"printf", "%s", kHostile}, dir_, dir_ / "out.txt", dir_ / "err.txt");
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(read_text(dir_ / "out.txt"), kHostile);
  EXPECT_FALSE(pwned());
}

TEST_F(Subprocess, WorkingFolderWithHostileName) {
  fs::create_directories(dir_ / kHostile);
  const ProgramResult r = run_program({"pwd"}, dir_ / kHostile, dir_ / "out.txt");
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(read_text(dir_ / "out.txt"), (dir_ / kHostile).string() + "\n");
  EXPECT_FALSE(pwned());
}

TEST_F(Subprocess, FailuresAreReportedNotThrown) {
  const ProgramResult missing = run_program({"organbem-no-such-program-x"}, dir_);
  EXPECT_FALSE(missing.started);
  EXPECT_EQ(missing.error, "organbem-no-such-program-x could not be started: No such file or directory");
  const ProgramResult status = run_program({"false"});
  EXPECT_TRUE(status.started);
  EXPECT_EQ(status.exit_status, 1);
  EXPECT_EQ(status.error, "false failed (exit status 1)");
  EXPECT_FALSE(run_program({}).started);
  const ProgramResult no_dir = run_program({"true"}, dir_ / "missing");
  EXPECT_FALSE(no_dir.ok());
  const ProgramResult no_file = run_program({"true"}, {}, dir_ / "missing" / "out.txt");
  EXPECT_FALSE(no_file.started);
}

TEST_F(Subprocess, GnuplotScriptNamesArePlain) {
  EXPECT_TRUE(plain_file_name("snapshot_0.350.gp"));
  EXPECT_FALSE(plain_file_name("a'b.gp"));
  EXPECT_FALSE(plain_file_name("../x.gp"));
  EXPECT_FALSE(plain_file_name(".hidden"));
  EXPECT_FALSE(plain_file_name(""));
  EXPECT_EQ(run_gnuplot(dir_, "x'; system('touch PWNED_a').gp"),
            "gnuplot script name 'x'; system('touch PWNED_a').gp' is not a plain file name");
  EXPECT_FALSE(pwned());
}

TEST_F(Subprocess, GnuplotRendersInAHostileFolder) {
  if (!run_program({"gnuplot", "--version"}).ok()) GTEST_SKIP() << "gnuplot is not installed";
  const fs::path folder = dir_ / kHostile;
  fs::create_directories(folder);
  write(kHostile + "/plot.gp", "set terminal pngcairo size 200,150\nset output 'plot.png'\nplot x\n");
  EXPECT_EQ(run_gnuplot(folder, "plot.gp"), "");
  EXPECT_GT(fs::file_size(folder / "plot.png"), 100u);
  // A failing script names gnuplot's own first error line.
  write(kHostile + "/bad.gp", "this_is_not_gnuplot\n");
  const std::string why = run_gnuplot(folder, "bad.gp");
  EXPECT_EQ(why, "gnuplot failed (exit status 1): \"bad.gp\" line 1: invalid command") << why;
  EXPECT_FALSE(pwned());
}

}  // namespace
}  // namespace organbem
