"""Processor profiles for the trade study: the sourced catalogue (``catalogue/*.yaml``), roofline
predictions from the kernels' cost models, and ``hpec study`` (:mod:`hpec.profiles.study`)."""
