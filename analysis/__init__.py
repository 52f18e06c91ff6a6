"""Analyses and command-line tools. Each CLI is a thin ``main(argv)`` over a
function a notebook can call."""
