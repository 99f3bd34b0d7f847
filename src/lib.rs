//! glenosim: a quasi-static solver for anatomic total shoulder arthroplasty.
//!
//! A rigid metal humeral head (sphere) is pressed into a linear-elastic polyethylene glenoid
//! implant by the muscles and external loads. The modules are layered, each importing only
//! from those after it in this line (ARCHITECTURE.md draws the rows):
//!
//! `parametric → output → study → scenario → impingement → input, motion → solve → contact, sharing → fe, muscle → mesh, geometry, signal`
//!
//! See ARCHITECTURE.md for the codemap and the path one pose takes through the code.

pub mod contact;
pub mod exit_status;
pub mod fe;
pub mod file_write;
pub mod geometry;
pub mod impingement;
pub mod input;
pub mod mesh;
pub mod motion;
pub mod muscle;
pub mod output;
pub mod parametric;
pub mod scenario;
pub mod signal;
pub mod sharing;
pub mod solve;
pub mod study;
