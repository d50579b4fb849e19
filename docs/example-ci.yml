# Example GitHub Actions workflow: gate pull requests on shadow quality.
# Copy to .github/workflows/shadowcheck.yml in your repository, next to your
# shadowcheck.toml (docs/ci.md) and your committed reference/ folder.
name: shadowcheck

on:
  pull_request:
  push:
    branches: [main]

jobs:
  shadows:
    runs-on: ubuntu-24.04
    timeout-minutes: 20
    steps:
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"

      # Dr.Jit's CPU backend needs libLLVM >= 16; moderngl renders headless through
      # Mesa's EGL (llvmpipe: software OpenGL 4.5, no GPU needed).
      - name: System libraries
        run: |
          sudo apt-get update -qq
          sudo apt-get install -y -qq --no-install-recommends libllvm18 libegl1 libegl-mesa0 libgl1-mesa-dri libgles2

      - name: Install shadowcheck
        run: python -m pip install "shadowcheck @ git+https://github.com/OWNER/shadowcheck"   # or your pinned version

      - name: Check the machine
        run: shadowcheck doctor

      # Exit 0: all thresholds pass; 1: a regression (the job fails); 2: a broken thresholds file.
      - name: Shadow-quality gate
        run: >
          shadowcheck check --config shadowcheck.toml
          --junit shadowcheck-junit.xml
          --markdown shadowcheck-summary.md
          --report shadowcheck-report

      - name: Upload results
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: shadowcheck
          path: |
            shadowcheck-junit.xml
            shadowcheck-summary.md
            shadowcheck-report/
          if-no-files-found: ignore

      # A truth entry that was missing was traced and stored under reference/:
      # show which, so they can be committed (the next run then reads them).
      - name: New reference entries
        if: always()
        run: git status --short reference/ || true
