//! Integration tests, one binary (ripgrep style): each module pins one capability.

mod it;
