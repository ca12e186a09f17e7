// Publishes pattern payloads with the official lcm.jar, whose UDPM provider frames differently
// from liblcm (64000-byte fragments, NUL not counted in the short-message threshold).
//
// Usage: java -cp lcm.jar:DIR JavaPub URL
// Reads lines "CHANNEL SALT SIZE" on stdin; for each publishes a payload whose byte i is
// (i*7 + SALT) % 251 (the same pattern as hsc_tests::payload::pattern) and prints SENT.
// Driven line by line so the test can ask again for a message the kernel dropped.

import java.io.BufferedReader;
import java.io.InputStreamReader;
import lcm.lcm.LCM;

public class JavaPub {
    public static void main(String[] args) throws Exception {
        LCM lc = new LCM(args[0]);
        BufferedReader in = new BufferedReader(new InputStreamReader(System.in));
        String line;
        while ((line = in.readLine()) != null) {
            String[] parts = line.trim().split("\\s+");
            if (parts.length != 3) {
                continue;
            }
            int salt = Integer.parseInt(parts[1]);
            int size = Integer.parseInt(parts[2]);
            byte[] data = new byte[size];
            for (int i = 0; i < size; i++) {
                data[i] = (byte) (((long) i * 7 + salt) % 251);
            }
            lc.publish(parts[0], data, 0, size);
            System.out.println("SENT");
            System.out.flush();
        }
        lc.close();
        System.exit(0);
    }
}
