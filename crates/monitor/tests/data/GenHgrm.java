// Generates the reference .hgrm files of crates/monitor/tests/it/recording/hgrm.rs with
// HdrHistogram's own Java implementation (Debian package libhdrhistogram-java 2.1.11):
//
//   javac -cp /usr/share/java/hdrhistogram.jar -d /tmp GenHgrm.java
//   java -cp /usr/share/java/hdrhistogram.jar:/tmp GenHgrm .
//
// run in this folder. Every histogram is new Histogram(1, 60_000_000_000L, 3), the
// bounds the monitor records with (ns).
import java.io.*;
import java.nio.file.*;
import org.HdrHistogram.Histogram;

public class GenHgrm {
    static Histogram fresh() {
        return new Histogram(1L, 60_000_000_000L, 3);
    }

    static void write(Histogram h, String name, int ticks, double ratio) throws IOException {
        try (PrintStream out = new PrintStream(new FileOutputStream(name), false, "UTF-8")) {
            h.outputPercentileDistribution(out, ticks, ratio);
        }
    }

    public static void main(String[] args) throws IOException {
        Path dir = Paths.get(args.length > 0 ? args[0] : ".");
        Histogram mixed = fresh();
        for (String line : Files.readAllLines(dir.resolve("hgrm_values.txt"))) {
            line = line.trim();
            if (line.isEmpty() || line.startsWith("#")) continue;
            mixed.recordValue(Long.parseLong(line));
        }
        write(mixed, dir.resolve("mixed_t5_us.hgrm").toString(), 5, 1000.0);
        write(mixed, dir.resolve("mixed_t1_ns.hgrm").toString(), 1, 1.0);

        Histogram uniform = fresh();
        for (long v = 1; v <= 10_000; v++) uniform.recordValue(v);
        write(uniform, dir.resolve("uniform_t5_us.hgrm").toString(), 5, 1000.0);

        write(fresh(), dir.resolve("empty_t5_us.hgrm").toString(), 5, 1000.0);
    }
}
