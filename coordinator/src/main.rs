//! The `skyisles` executable: the command of the `skyisles` library.

fn main() -> std::process::ExitCode {
    skyisles::main()
}
