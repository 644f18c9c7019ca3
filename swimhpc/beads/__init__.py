"""The Maxey-Riley bead-spring solver (section 2.2 and appendix A of the paper)."""
