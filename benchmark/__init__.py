"""The benchmark behind `curved_glass bench`: the paper's Tables 2 and 3, accuracy
against Cycles, scaling curves, plots and an image strip. See bench/README.md.

bench_runner.run_bench is the entry point; the modules here are its pieces:

- config    the three modes (full, quick, smoke) and their sizes
- imaging   Cycles/EEVEE renders, the glass mask, PSNR and SSIM, PNG output
- cubemap   the environment-mapping baseline: six faces and their lookup
- viewdraw  drawing the final view on the GPU with either reflection texture
- cases     scenes, timed reflection updates, geometry scaling
- plots     a small numpy plotter
- report    results.json validation, results.md, the targets
- runner    the order in which all of it runs
"""
