"""Local and global sensitivity analysis, parameter estimation and experiment design (thesis Ch 3-5)."""
