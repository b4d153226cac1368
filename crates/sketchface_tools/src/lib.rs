//! sketchface's development tools, apart from the library a studio links:
//! the examples make and tabulate the truth set (`make_truth_set`,
//! `make_strokes`, `truth_table`, `scale_eval`), profile F2 (`profile_lse`,
//! `reach_decay`), run ICT at production sizes (`production_rigs`, with
//! [`subdivide`]) and measure the monitor while a stroke is dragged
//! (`drag_fps`). Each example's first lines give its command.

pub mod subdivide;
