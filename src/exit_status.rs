//! The exit codes of the command line, named in one place (README "Exit codes").

/// How a `glenosim` command ended, as the process exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitStatus {
    /// Everything asked for was done.
    Success,
    /// An internal failure (a solver breakdown, a result file that cannot be written).
    Internal,
    /// Bad input (scenario, mesh, table): the message names the file and the key or line;
    /// nothing is written.
    BadInput,
    /// The run finished but a load step did not converge or a study's variant failed; the
    /// results are written and marked.
    Unfinished,
    /// Stopped by Ctrl-C (the shell's 128 + SIGINT).
    Stopped,
}

impl ExitStatus {
    /// The number the process exits with.
    pub fn code(self) -> u8 {
        match self {
            ExitStatus::Success => 0,
            ExitStatus::Internal => 1,
            ExitStatus::BadInput => 2,
            ExitStatus::Unfinished => 3,
            ExitStatus::Stopped => 130,
        }
    }
}

impl From<ExitStatus> for std::process::ExitCode {
    fn from(status: ExitStatus) -> Self {
        std::process::ExitCode::from(status.code())
    }
}
