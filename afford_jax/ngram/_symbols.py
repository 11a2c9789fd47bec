"""The n-gram models' reserved tokens and ARPA's log10(0), shared by the model, its training and
its array tables (a module of its own, so that none of them imports another for these)."""

BOS = "<s>"
EOS = "</s>"
# ARPA's stand-in for log10(0): SRILM writes it for "<s>", which is never predicted.
LOG_ZERO = -99.0
