# A CI workflow (GitHub Actions syntax) that flies every mission of a folder against the T3 stack
# and publishes one test case per mission. Copy it to .github/workflows/ in a repository that
# holds this workspace (or depends on t3d) and a folder of .plan / .waypoints files.
name: missions

on:
  push:
  pull_request:

jobs:
  missions:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - name: Build t3d
        run: cargo build --release -p t3-daemon --bin t3d
      - name: Fly the missions (lockstep, both cores)
        # Exit status 1 fails the job when a mission fails; the report is written either way.
        run: ./target/release/t3d mission run examples/missions --seed 1 --junit missions.xml --report mission-report
      - name: Publish the test report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: missions.xml
      - name: Keep the plots and summaries
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: mission-report
          path: mission-report/
